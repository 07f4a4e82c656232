# rig_link_c: the rig side of the rig link in C99 (docs/rig_link.md), a library for a rig's
# real-time target, an example rig server on Linux, and the tests' drivers.
#   cmake -S rig_link_c -B rig_link_c/build && cmake --build rig_link_c/build
# Options: RL_SANITIZE=ON builds everything with -fsanitize=address,undefined.
# The crypto back ends: OpenSSL's libcrypto (required) and mbed TLS (built when found); each
# gets its own library and vector test (rig_link_openssl, rig_link_mbedtls).
cmake_minimum_required(VERSION 3.16)
project(rig_link_c C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
option(RL_SANITIZE "build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

# -ffp-contract=off: no fused multiply-add, so the example rig's floating-point operations are
# those of test_rig_bridge/rig.py, bit for bit
add_compile_options(-Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion
                    -ffp-contract=off)
if(RL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_path(MBEDTLS_INCLUDE_DIR mbedtls/md.h)
find_library(MBEDCRYPTO_LIBRARY mbedcrypto)

set(backends openssl)
if(MBEDTLS_INCLUDE_DIR AND MBEDCRYPTO_LIBRARY)
  list(APPEND backends mbedtls)
else()
  message(STATUS "mbed TLS not found (libmbedtls-dev): only the OpenSSL back end is built")
endif()

enable_testing()
foreach(be IN LISTS backends)
  add_library(rig_link_${be} STATIC src/rig_link.c src/rl_crypto_${be}.c)
  target_include_directories(rig_link_${be} PUBLIC include)
  target_link_libraries(rig_link_${be} PUBLIC m)
  if(be STREQUAL openssl)
    target_link_libraries(rig_link_${be} PUBLIC OpenSSL::Crypto)
  else()
    target_include_directories(rig_link_${be} PRIVATE ${MBEDTLS_INCLUDE_DIR})
    target_link_libraries(rig_link_${be} PUBLIC ${MBEDCRYPTO_LIBRARY})
  endif()
  add_executable(test_vectors_${be} test/test_vectors.c)
  target_link_libraries(test_vectors_${be} rig_link_${be})
  add_test(NAME vectors_${be} COMMAND test_vectors_${be})
  add_executable(rl_replay_${be} test/rl_replay.c)
  target_link_libraries(rl_replay_${be} rig_link_${be})
  add_executable(rl_rig_replay_${be} test/rl_rig_replay.c)
  target_link_libraries(rl_rig_replay_${be} rig_link_${be})
endforeach()

add_executable(rig_server examples/rig_server.c)
target_link_libraries(rig_server rig_link_openssl)
