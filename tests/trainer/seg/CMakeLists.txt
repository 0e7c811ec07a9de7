# Fine-tuning and evaluation: metrics, Lovász-softmax, label splits, the segmentation model file, sample building
# (test_seg), and the psa-finetune / psa-eval tools end to end on a tiny synthetic dataset (test_seg_cli).
psa_add_torch_test(test_seg SOURCES test_confusion_matrix.cpp test_lovasz.cpp test_label_split.cpp test_seg_model.cpp
                   test_seg_data.cpp test_linear_probe.cpp LIBS psa_trainer)
psa_add_torch_test(test_seg_cli SOURCES test_seg_cli.cpp LIBS psa_trainer)
if(TARGET psa-finetune AND TARGET psa-eval AND TARGET psa-probe AND TARGET psa-synth)
  add_dependencies(test_seg_cli psa-finetune psa-eval psa-probe psa-synth)
endif()
