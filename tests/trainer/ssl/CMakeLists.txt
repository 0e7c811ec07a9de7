# Pretraining model and losses (trainer/ssl): one binary, since each libtorch test binary costs ~0.6 s to start.
psa_add_torch_test(test_trainer_ssl SOURCES test_ssl_parts.cpp test_pretrain_model.cpp LIBS psa_trainer)
target_include_directories(test_trainer_ssl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
