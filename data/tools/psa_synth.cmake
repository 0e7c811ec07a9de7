# psa-synth: generates the synthetic SemanticKITTI-layout dataset (docs/synthetic.md).
add_executable(psa-synth ${CMAKE_CURRENT_LIST_DIR}/psa_synth.cpp)
target_link_libraries(psa-synth PRIVATE psa_synth)
psa_install_tools(psa-synth)
