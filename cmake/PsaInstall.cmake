# install() rules shared by the modules (docs/architecture.md): every library exports itself as psa::<name without
# the psa_ prefix> into the psa-ssl package, its headers go to include/, and every tool goes to bin/.
include(GNUInstallDirs)

# Public headers of `target` from `dir` (its include/ folder): used from the build tree, installed with it.
function(psa_public_headers target dir)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${dir}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  install(DIRECTORY ${dir}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN "*.in" EXCLUDE)
endfunction()

# Adds each library to the psa-ssl export set.
function(psa_install_libraries)
  foreach(target ${ARGN})
    string(REGEX REPLACE "^psa_" "" short ${target})
    set_target_properties(${target} PROPERTIES EXPORT_NAME ${short})
    install(TARGETS ${target} EXPORT psa-ssl-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  endforeach()
endfunction()

function(psa_install_tools)
  install(TARGETS ${ARGN} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()
