# selftouch::app — the `selftouch` command-line front end. Subcommands are added by the layers with
# selftouch_add_cli_command(SOURCES ... LIBS ...) and register themselves via SELFTOUCH_CLI_COMMAND.
add_library(selftouch_app STATIC src/cli.cpp)
add_library(selftouch::app ALIAS selftouch_app)
target_include_directories(selftouch_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_app PUBLIC selftouch::host_base)
selftouch_project_target(selftouch_app)
