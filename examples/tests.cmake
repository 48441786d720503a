# The tutorial's programs as tests, on data they generate: the forest is trained once (a
# fixture) and registered in the generated scene; each program exits 1 when its pose is
# wrong against the scene's ground truth. Then bad input, and the listings in the tutorial.
set(forest ${CMAKE_CURRENT_BINARY_DIR}/demo_object.ihf)
add_test(NAME example_train_forest COMMAND train_forest --out ${forest} --overwrite)
set_tests_properties(example_train_forest PROPERTIES FIXTURES_SETUP example_forest TIMEOUT 600)
add_test(NAME example_register_object COMMAND register_object --forest ${forest})
add_test(NAME example_ihf_icp COMMAND ihf_icp --forest ${forest})

# expect_failure.cmake runs a command and passes only for the given exit status and message.
function(example_expect_failure name status message)
  add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DSTATUS=${status} "-DMESSAGE=${message}"
                                -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_failure.cmake -- ${ARGN})
endfunction()
example_expect_failure(example_train_refuses_overwrite 2 "exists; pass --overwrite"
  $<TARGET_FILE:train_forest> --out ${forest})
example_expect_failure(example_register_missing_forest 1 "missing.ihf"
  $<TARGET_FILE:register_object> --forest ${CMAKE_CURRENT_BINARY_DIR}/missing.ihf)
example_expect_failure(example_register_bad_box 1 "--box: 'x' is not a number"
  $<TARGET_FILE:register_object> --forest ${forest} --depth ${CMAKE_CURRENT_BINARY_DIR}/none.png
  --camera 572.4,573.6,325.3,242.0 --box 10,20,x,40)
example_expect_failure(example_ihf_icp_missing_cloud 1 "cannot read the point cloud"
  $<TARGET_FILE:ihf_icp> --forest ${forest} --cloud ${CMAKE_CURRENT_BINARY_DIR}/missing.pcd --box 1,2,3,4)
set_tests_properties(example_register_object example_ihf_icp example_train_refuses_overwrite
  example_register_bad_box example_ihf_icp_missing_cloud
  PROPERTIES FIXTURES_REQUIRED example_forest TIMEOUT 300)

# The code blocks of doc/tutorial.md are these files, byte for byte.
add_test(NAME example_tutorial_listings COMMAND ${CMAKE_COMMAND}
  -DTUTORIAL=${CMAKE_CURRENT_SOURCE_DIR}/../doc/tutorial.md -DEXAMPLES=${CMAKE_CURRENT_SOURCE_DIR}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/check_listings.cmake)
