# Thin main()s of the data-level tools; each tool has its own .cmake fragment.
include(${CMAKE_CURRENT_SOURCE_DIR}/psa_inspect.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/psa_synth.cmake)
