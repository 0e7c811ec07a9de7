# Python interop of MinkUNet weights (docs/interop.md): torch.save files, the MinkowskiEngine layout, strict import
# (test_interop, which reads the Python-written files in fixtures/), psa-export end to end (test_export_cli), and,
# where Debian's python3-torch is installed, the Python side (test_python_interop.py).
psa_add_torch_test(test_interop SOURCES test_interop.cpp LIBS psa_trainer)
target_compile_definitions(test_interop PRIVATE PSA_INTEROP_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

add_executable(interop_probe interop_probe.cpp)
target_link_libraries(interop_probe PRIVATE psa_trainer)
psa_add_torch_test(test_export_cli SOURCES test_export_cli.cpp LIBS psa_trainer)
if(TARGET psa-export AND TARGET psa-finetune AND TARGET psa-synth)
  add_dependencies(test_export_cli psa-export psa-finetune psa-synth)
endif()

# The Python side runs with Debian's interpreter (/usr/bin/python3 first: a pyenv or venv python on PATH usually has
# no python3-torch); it exits 77 (CTest: skipped) with a message when torch cannot be imported.
find_program(PSA_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT PSA_PYTHON3)
  find_program(PSA_PYTHON3 NAMES python3)
endif()
if(PSA_PYTHON3)
  add_test(NAME test_python_interop
           COMMAND ${PSA_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_python_interop.py --export $<TARGET_FILE:psa-export>
                   --probe $<TARGET_FILE:interop_probe> --fixture ${CMAKE_CURRENT_SOURCE_DIR}/reference_minkunet_state_dict.txt)
  set_tests_properties(test_python_interop PROPERTIES SKIP_RETURN_CODE 77)
else()
  message(STATUS "test_python_interop not added: no python3 found (scripts/setup.sh installs python3-torch)")
endif()
