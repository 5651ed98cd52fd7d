//! Random streams. The dynamics of a run draw from one stream, `Pcg64::seed_from_u64(seed)`,
//! exactly as the reference model's one generator; anything that must not change the
//! dynamics (sensor noise today, every scenario rule later) draws from a stream of its
//! own, derived from the same seed and a fixed stream id, so that switching it on or off
//! leaves the arrivals, hazard flips and moves of the run unchanged (paired comparisons).

use rand::SeedableRng;
use rand_pcg::Pcg64;

/// The PRNG of every run: PCG XSL RR 128/64 (`rand_pcg::Pcg64`).
pub type SimRng = Pcg64;

/// The ids of the streams beside the dynamics. Each is XORed into the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The environment's sensor noise (`observation.field_noise`).
    SensorNoise = 0x5EED_0F5E_4503_0B5E,
    /// The built-in controller's imperfect sensing (`[sensing]`).
    Sensing = 0x5E45_1A6F_0000_0001,
    /// Carrier failures and repairs (`[failures]`).
    Failures = 0xFA11_0E25_0000_0002,
    /// Intermittent demand beacons (`[beacons]`).
    Beacons = 0xBEAC_0125_0000_0003,
    /// Where demands arrive (`[hotspots]`).
    Hotspots = 0x4075_9075_0000_0004,
}

/// The dynamics stream of run `seed`.
pub fn dynamics(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

/// Stream `stream` of run `seed`.
pub fn stream(seed: u64, stream: Stream) -> SimRng {
    SimRng::seed_from_u64(seed ^ stream as u64)
}
