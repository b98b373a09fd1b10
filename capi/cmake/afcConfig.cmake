# The CMake package of libafc, the afc controller's C library (crate afc-capi).
#
#   find_package(afc 0.4 REQUIRED)                        # the controller
#   find_package(afc 0.4 REQUIRED COMPONENTS emulator)    # and the parts a build may hold:
#                                                         # scenario, emulator, wire
#   target_link_libraries(my_controller PRIVATE afc::afc)         # libafc.so
#   target_link_libraries(my_controller PRIVATE afc::afc_static)  # libafc.a
#
# A component is found when the installed library was built with it: its afc_features.h,
# beside afc.h, defines AFC_FEATURE_<COMPONENT>. Installed by `cargo cinstall -p afc-capi` or
# tools/install-capi.sh in PREFIX/share/afc/cmake; everything is found relative to this file.

get_filename_component(_afc_prefix "${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)

find_path(afc_INCLUDE_DIR afc.h PATHS "${_afc_prefix}/include/afc" NO_DEFAULT_PATH)
set(_afc_libdirs "${_afc_prefix}/lib" "${_afc_prefix}/lib64")
if(CMAKE_LIBRARY_ARCHITECTURE)
  list(APPEND _afc_libdirs "${_afc_prefix}/lib/${CMAKE_LIBRARY_ARCHITECTURE}")
endif()
find_library(afc_SHARED_LIBRARY NAMES libafc.so afc PATHS ${_afc_libdirs} NO_DEFAULT_PATH)
find_library(afc_STATIC_LIBRARY NAMES libafc.a PATHS ${_afc_libdirs} NO_DEFAULT_PATH)

set(afc_FOUND TRUE)
if(NOT afc_INCLUDE_DIR OR NOT EXISTS "${afc_INCLUDE_DIR}/afc_features.h")
  set(afc_FOUND FALSE)
  set(afc_NOT_FOUND_MESSAGE "afc: no afc.h and afc_features.h in ${_afc_prefix}/include/afc")
elseif(NOT afc_SHARED_LIBRARY AND NOT afc_STATIC_LIBRARY)
  set(afc_FOUND FALSE)
  set(afc_NOT_FOUND_MESSAGE "afc: no libafc.so or libafc.a in ${_afc_libdirs}")
endif()

if(afc_FOUND)
  # The parts this build holds, from afc_features.h.
  file(STRINGS "${afc_INCLUDE_DIR}/afc_features.h" _afc_defines REGEX "^#define AFC_FEATURE_[A-Z]+ ")
  set(afc_COMPONENTS "")
  foreach(_afc_define IN LISTS _afc_defines)
    string(REGEX REPLACE "^#define AFC_FEATURE_([A-Z]+) .*$" "\\1" _afc_part "${_afc_define}")
    string(TOLOWER "${_afc_part}" _afc_part)
    list(APPEND afc_COMPONENTS "${_afc_part}")
  endforeach()
  set(_afc_unknown "")
  foreach(_afc_component IN LISTS afc_FIND_COMPONENTS)
    if(NOT _afc_component MATCHES "^(scenario|emulator|wire)$")
      set(afc_${_afc_component}_FOUND FALSE)
      set(_afc_unknown "${_afc_component}")
    elseif(_afc_component IN_LIST afc_COMPONENTS)
      set(afc_${_afc_component}_FOUND TRUE)
    else()
      set(afc_${_afc_component}_FOUND FALSE)
    endif()
    if(NOT afc_${_afc_component}_FOUND AND afc_FIND_REQUIRED_${_afc_component})
      set(afc_FOUND FALSE)
      if(_afc_unknown)
        set(afc_NOT_FOUND_MESSAGE
          "afc: no component '${_afc_component}' (there are: scenario, emulator, wire)")
      else()
        set(afc_NOT_FOUND_MESSAGE
          "afc: the library in ${_afc_prefix} was built without '${_afc_component}' (it holds: \
${afc_COMPONENTS}); reinstall it with --features ${_afc_component}")
      endif()
      break()
    endif()
  endforeach()
endif()

if(afc_FOUND)
  set(afc_INCLUDE_DIRS "${afc_INCLUDE_DIR}")
  # What a static link of the Rust runtime needs from the system.
  find_package(Threads REQUIRED)
  set(_afc_system_libs Threads::Threads m ${CMAKE_DL_LIBS})
  if(afc_SHARED_LIBRARY AND NOT TARGET afc::afc)
    add_library(afc::afc SHARED IMPORTED)
    set_target_properties(afc::afc PROPERTIES
      IMPORTED_LOCATION "${afc_SHARED_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${afc_INCLUDE_DIR}")
  endif()
  if(afc_STATIC_LIBRARY AND NOT TARGET afc::afc_static)
    add_library(afc::afc_static STATIC IMPORTED)
    set_target_properties(afc::afc_static PROPERTIES
      IMPORTED_LOCATION "${afc_STATIC_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${afc_INCLUDE_DIR}"
      INTERFACE_LINK_LIBRARIES "${_afc_system_libs}")
  endif()
  if(NOT afc_FIND_QUIETLY)
    message(STATUS "Found afc ${afc_VERSION}: ${_afc_prefix} (components: ${afc_COMPONENTS})")
  endif()
endif()
