#pragma once
// The iterative Hough forest (method.md sections 4 and 6), all of it: training from rendered
// views of a mesh or of a point-cloud model (doc/cloud_models.md), and registration of that
// object in a depth crop given a coarse 2D box. Each part has its own header, to include
// alone:
//   ihf_model.h        IhfTrainingOptions, IhfModel (the forest and its .ihf file)
//   ihf_training.h     trainIhf()
//   ihf_options.h      IhfOptions, setIhfOptions()
//   ihf_estimator.h    IhfEstimator, IhfResult (no renderer)
//   clutter_removal.h  removeClutter(), depthFit()
// Plain C++ core: the PCL-facing pcl::IterativeHoughForestRegistration wraps it.
#include <hocp/registration/clutter_removal.h>
#include <hocp/registration/ihf_estimator.h>
#include <hocp/registration/ihf_model.h>
#include <hocp/registration/ihf_options.h>
#include <hocp/registration/ihf_training.h>
