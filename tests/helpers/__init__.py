"""Code the tests share: brute-force oracles, fuzz mutations, a shell-like process start."""
