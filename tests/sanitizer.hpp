// Which sanitizer the tests run under, for the few checks a sanitizer's
// runtime changes on purpose (ASan keeps freed memory in quarantine). GCC
// says so with __SANITIZE_ADDRESS__, clang 14 only through __has_feature.
#pragma once

namespace tw::test {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

}  // namespace tw::test
