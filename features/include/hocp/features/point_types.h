#pragma once
// Named, registered HoCP descriptor point types (d = 128, 256, 512): PCD I/O and
// pcl::KdTreeFLANN work with them (pcl::Histogram<N> is not registered for either).
#include <pcl/point_representation.h>
#include <pcl/register_point_struct.h>

#include <ostream>

namespace pcl {

#define HOCP_DEFINE_SIGNATURE(D)                                                                                       \
  /** \brief HoCP descriptor, d = D raw control-point counts (NaN for invalid centres). */                             \
  struct HoCPSignature##D {                                                                                            \
    float histogram[D] = {0.f}; /**< the d bins */                                                                     \
    /** \brief d, as PCL's feature point types report it. */                                                           \
    static constexpr int descriptorSize() { return D; }                                                                \
    inline constexpr HoCPSignature##D() = default;                                                                     \
    friend std::ostream& operator<<(std::ostream& os, const HoCPSignature##D& p)                                       \
    {                                                                                                                  \
      os << "(";                                                                                                       \
      for (int i = 0; i < D; ++i)                                                                                      \
        os << (i ? ", " : "") << p.histogram[i];                                                                       \
      return os << ")";                                                                                                \
    }                                                                                                                  \
  };

HOCP_DEFINE_SIGNATURE(128)
HOCP_DEFINE_SIGNATURE(256)
HOCP_DEFINE_SIGNATURE(512)
#undef HOCP_DEFINE_SIGNATURE

} // namespace pcl

POINT_CLOUD_REGISTER_POINT_STRUCT(pcl::HoCPSignature128, (float[128], histogram, histogram))
POINT_CLOUD_REGISTER_POINT_STRUCT(pcl::HoCPSignature256, (float[256], histogram, histogram))
POINT_CLOUD_REGISTER_POINT_STRUCT(pcl::HoCPSignature512, (float[512], histogram, histogram))

namespace pcl {
// The generic DefaultPointRepresentation keeps only the first 3 floats: use all of them.
template <>
class DefaultPointRepresentation<HoCPSignature128> : public DefaultFeatureRepresentation<HoCPSignature128> {
};
template <>
class DefaultPointRepresentation<HoCPSignature256> : public DefaultFeatureRepresentation<HoCPSignature256> {
};
template <>
class DefaultPointRepresentation<HoCPSignature512> : public DefaultFeatureRepresentation<HoCPSignature512> {
};
} // namespace pcl
