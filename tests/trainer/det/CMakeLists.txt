# Detection: the KITTI metrics (test_det).
psa_add_torch_test(test_det SOURCES test_kitti_ap.cpp test_center_head.cpp test_detection_model.cpp test_detection_sample.cpp test_gt_sampling.cpp LIBS psa_trainer)
# psa-eval --task detection end to end.
psa_add_torch_test(test_det_cli SOURCES test_det_cli.cpp LIBS psa_trainer)
if(TARGET psa-eval AND TARGET psa-synth)
  add_dependencies(test_det_cli psa-eval psa-synth)
endif()
# psa-detect end to end.
psa_add_torch_test(test_detect_cli SOURCES test_detect_cli.cpp LIBS psa_trainer)
if(TARGET psa-detect AND TARGET psa-eval AND TARGET psa-synth)
  add_dependencies(test_detect_cli psa-detect psa-eval psa-synth)
endif()
