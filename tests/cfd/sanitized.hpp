#pragma once
// COR_TEST_SANITIZED is 1 under AddressSanitizer (GCC's __SANITIZE_ADDRESS__, Clang's __has_feature), where
// the coupled tests run ~10x slower and use smaller beds or shorter runs.
#if defined(__SANITIZE_ADDRESS__)
#define COR_TEST_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define COR_TEST_SANITIZED 1
#endif
#endif
