# psa-export (state_dicts for Python loaders, and back); docs/interop.md.
add_executable(psa-export ${CMAKE_CURRENT_LIST_DIR}/psa_export.cpp)
target_link_libraries(psa-export PRIVATE psa_trainer)
psa_install_tools(psa-export)
