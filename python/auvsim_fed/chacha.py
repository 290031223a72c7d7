"""The Rust core's random streams (`shared/core/src/rng.rs`), for the draws a
Python federate must reproduce bit for bit (R-STAR-GOTO's phase and first point).

A stream is keyed by (seed, episode, entity, purpose, counter), hashed with
SplitMix64's finaliser into a `ChaCha8Rng::seed_from_u64` (rand_core 0.9:
PCG32 fills the 32-byte key); its output is the ChaCha8 keystream (64-bit
counter, stream 0) as little-endian 32-bit words. The samplers are rand 0.9's:
`random::<f64>()` is the next u64 shifted right by 11 times 2^-53;
`random_range(0..n)` for a small `usize` is Canon's widening multiply on u32
(with its one correction draw), as `UniformInt::<u32>::sample_single_inclusive`.
"""

M64 = (1 << 64) - 1
M32 = (1 << 32) - 1

# Purposes (Rust `rng::Purpose`).
CURRENT, STAR, SAT_DROP, WIFI_DROP = 1, 2, 3, 4


def _mix(z: int) -> int:
    z = (z + 0x9E3779B97F4A7C15) & M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return z ^ (z >> 31)


def _rotl(x: int, n: int) -> int:
    return ((x << n) | (x >> (32 - n))) & M32


def _block(key: list, counter: int) -> list:
    """One ChaCha8 block: 16 words."""
    s = [0x61707865, 0x3320646E, 0x79622D32, 0x6B206574, *key, counter & M32, counter >> 32, 0, 0]
    x = list(s)

    def qr(a, b, c, d):
        x[a] = (x[a] + x[b]) & M32
        x[d] = _rotl(x[d] ^ x[a], 16)
        x[c] = (x[c] + x[d]) & M32
        x[b] = _rotl(x[b] ^ x[c], 12)
        x[a] = (x[a] + x[b]) & M32
        x[d] = _rotl(x[d] ^ x[a], 8)
        x[c] = (x[c] + x[d]) & M32
        x[b] = _rotl(x[b] ^ x[c], 7)

    for _ in range(4):  # 8 rounds: 4 double rounds
        qr(0, 4, 8, 12)
        qr(1, 5, 9, 13)
        qr(2, 6, 10, 14)
        qr(3, 7, 11, 15)
        qr(0, 5, 10, 15)
        qr(1, 6, 11, 12)
        qr(2, 7, 8, 13)
        qr(3, 4, 9, 14)
    return [(a + b) & M32 for a, b in zip(x, s)]


class Stream:
    """One keyed stream (Rust `rng::stream`)."""

    def __init__(self, seed: int, episode: int, entity: int, purpose: int, counter: int):
        h = _mix(seed & M64)
        for part in (episode, entity, purpose, counter):
            h = _mix(h ^ (part & M64))
        self.key = []
        state = h
        for _ in range(8):  # rand_core's seed_from_u64: PCG32, one word per 4 bytes
            state = (state * 6364136223846793005 + 11634580027462260723) & M64
            xorshifted = (((state >> 18) ^ state) >> 27) & M32
            rot = state >> 59
            self.key.append(((xorshifted >> rot) | (xorshifted << ((32 - rot) % 32))) & M32)
        self.words, self.block = [], 0

    def next_u32(self) -> int:
        if not self.words:
            self.words = _block(self.key, self.block)
            self.block += 1
        return self.words.pop(0)

    def next_u64(self) -> int:
        lo = self.next_u32()
        return lo | (self.next_u32() << 32)

    def random_f64(self) -> float:
        """rand's `random::<f64>()`: [0, 1) with 53 random bits."""
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def random_below(self, n: int) -> int:
        """rand's `random_range(0..n)` for a `usize` n ≤ 2^32 (biased Canon)."""
        rng = n & M32
        tmp = self.next_u32() * rng
        result, lo = tmp >> 32, tmp & M32
        if lo > ((-rng) & M32):
            new_hi = (self.next_u32() * rng) >> 32
            result += 1 if lo + new_hi > M32 else 0
        return result
