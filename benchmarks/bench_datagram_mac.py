"""Cost of a keyed tag on each rig datagram (docs/rig-protocol.md, "Trust model").

    python benchmarks/bench_datagram_mac.py

Prints the best of 5 repeats of 200,000 calls, in microseconds a call, for the keyed hashes
Python's standard library offers, over a SAMPLE-sized (96 bytes) and a COMMAND-sized
(32 bytes) datagram, with a 16-byte tag; and the constant-time compare a receiver adds.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import timeit

KEY = os.urandom(32)
SAMPLE = os.urandom(96)
COMMAND = os.urandom(32)
N = 200_000


def best_us(fn) -> float:
    return min(timeit.repeat(fn, number=N, repeat=5)) / N * 1e6


def main() -> None:
    cases = {
        "HMAC-SHA256, SAMPLE": lambda: hmac.digest(KEY, SAMPLE, "sha256"),
        "keyed BLAKE2b, SAMPLE": lambda: hashlib.blake2b(SAMPLE, key=KEY,
                                                         digest_size=16).digest(),
        "keyed BLAKE2b, COMMAND": lambda: hashlib.blake2b(COMMAND, key=KEY,
                                                          digest_size=16).digest(),
        "keyed BLAKE2s, SAMPLE": lambda: hashlib.blake2s(SAMPLE, key=KEY,
                                                         digest_size=16).digest(),
        "compare_digest (verify)": lambda: hmac.compare_digest(SAMPLE[:16], SAMPLE[:16]),
    }
    for name, fn in cases.items():
        print(f"{name:28s} {best_us(fn):6.3f} us")


if __name__ == "__main__":
    main()
