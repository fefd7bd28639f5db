# tclf_toml: toml++ header-only in no-exceptions mode. Every user links it so all translation
# units agree on TOML_EXCEPTIONS (mixing modes breaks the ODR).
find_path(TCLF_TOMLPLUSPLUS_INCLUDE toml++/toml.h REQUIRED)
tclf_add_library(tclf_toml INTERFACE)
target_include_directories(tclf_toml SYSTEM INTERFACE ${TCLF_TOMLPLUSPLUS_INCLUDE})
target_compile_definitions(tclf_toml INTERFACE TOML_EXCEPTIONS=0 TOML_HEADER_ONLY=1)

# tclf_config: parse + validate the firmware TOML; build trajectory and constraint objects.
tclf_add_library(tclf_config STATIC src/config.cpp src/config_schema.cpp src/certificate.cpp src/build.cpp
                                      src/config_fingerprint.cpp src/config_overlay.cpp
                                      src/ros2_names.cpp)
add_library(tclf::config ALIAS tclf_config)
target_include_directories(tclf_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_config PUBLIC tclf_core PRIVATE tclf_toml)

# tclf-config-doc --markdown: the configuration reference of docs/configuration.md, from the schema.
tclf_add_executable(tclf_config_doc_tool src/config_doc_main.cpp)
set_target_properties(tclf_config_doc_tool PROPERTIES OUTPUT_NAME tclf-config-doc)
target_link_libraries(tclf_config_doc_tool PRIVATE tclf_config tclf_version)
