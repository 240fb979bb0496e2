#pragma once
// OpenSSL's cleanup at exit, turned off for processes that run gRPC over TLS (the Spot SDK and the emulator).
//
// Debian 12's gRPC (1.51) initialises OpenSSL 3 with its default atexit handler, OPENSSL_cleanup, which frees
// OpenSSL's global state when main returns while gRPC's event-engine threads are still running and still use it
// (upstream: grpc/grpc#38539; gRPC 1.83 stopped registering that handler). Seen here once in 20 t2a-spot episodes
// against the emulator: a segfault in libcrypto after a completed episode, which lost the program's buffered output
// and its exit status. Asking OpenSSL for no atexit handler before anything else initialises it leaves that memory
// to the operating system, as the process ends anyway. The first initialisation decides, so this must run before
// the first TLS channel or server; calls after that change nothing and are harmless.

#include <openssl/crypto.h>

namespace t2a::spot {

inline void skip_openssl_cleanup_at_exit() { OPENSSL_init_crypto(OPENSSL_INIT_NO_ATEXIT, nullptr); }

}  // namespace t2a::spot
