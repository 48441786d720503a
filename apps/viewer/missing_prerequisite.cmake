# Run by ctest in place of the hocp_view test when it cannot run: fail with the reason.
message(FATAL_ERROR "hocp_view test cannot run: ${REASON}")
