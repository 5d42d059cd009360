//! Reassembles LIDAR scans from their [`LidarSegment`] frames (`docs/SPEC.md` section 8: a scan
//! assembled from two sequence numbers is never used).
//!
//! A scan is used only when its [`SEGMENT_COUNT`] segments all carry one sequence number and arrive
//! in order, each once. Every other scan is dropped whole and counted once, under the first fault
//! that settles its fate:
//! - **mixed**: a segment of another sequence number arrives in the middle of a scan (not as the
//!   first segment of the next scan). The foreign sequence's remaining segments are ignored too,
//!   up to the next segment 0;
//! - **incomplete**: the next scan starts (segment 0 of a new sequence) while this one misses a
//!   segment, or a scan is seen without its segment 0 (its head was lost);
//! - **out of order**: all segments arrived, but not in order, or one arrived twice (also a
//!   segment of a scan that was already used).

use policy_core::N_RAYS;
use policy_core::can::{LidarSegment, RAYS_PER_SEGMENT, SEGMENT_COUNT};

const FULL: u16 = (1 << SEGMENT_COUNT) - 1;

/// Counters of scans the assembler dropped (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssemblyFaults {
    /// Scans mixed with a segment of another sequence number.
    pub mixed: u16,
    /// Scans with a segment missing.
    pub incomplete: u16,
    /// Scans whose segments arrived out of order or twice.
    pub out_of_order: u16,
}

impl AssemblyFaults {
    /// All scans dropped.
    pub fn total(&self) -> u16 {
        self.mixed
            .wrapping_add(self.incomplete)
            .wrapping_add(self.out_of_order)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// No scan in progress.
    Idle,
    /// Collecting scan `seq`: `mask` has a bit per segment received; `disordered` once a segment
    /// came out of order or twice.
    Collecting {
        seq: u8,
        mask: u16,
        next: u8,
        disordered: bool,
    },
    /// Ignoring the rest of scan `seq`, already counted as dropped.
    Discarding { seq: u8 },
}

/// A complete scan: its sequence number and its 24 ranges in mm (0 = no return).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scan {
    /// Sequence number of all its segments.
    pub seq: u8,
    /// Ranges in mm, ray 0 ahead, counter-clockwise.
    pub ranges_mm: [u16; N_RAYS],
}

impl Scan {
    /// The ranges in metres (0.0 for no return, which the state's cleaning rule maps to the
    /// LIDAR's maximum).
    pub fn ranges_m(&self) -> [f32; N_RAYS] {
        self.ranges_mm
            .map(|mm| f32::from(mm) / policy_core::can::RANGE_UNITS_PER_M)
    }
}

/// The scan assembler: fixed memory, no allocation.
#[derive(Clone, Debug)]
pub struct ScanAssembler {
    state: State,
    ranges_mm: [u16; N_RAYS],
    last_used: Option<u8>,
    faults: AssemblyFaults,
}

impl Default for ScanAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl ScanAssembler {
    /// An assembler with no scan in progress.
    pub const fn new() -> Self {
        Self {
            state: State::Idle,
            ranges_mm: [0; N_RAYS],
            last_used: None,
            faults: AssemblyFaults {
                mixed: 0,
                incomplete: 0,
                out_of_order: 0,
            },
        }
    }

    /// Scans dropped so far.
    pub fn faults(&self) -> AssemblyFaults {
        self.faults
    }

    /// Feeds one segment; returns the scan it completes, if it completes a usable one.
    pub fn push(&mut self, segment: &LidarSegment) -> Option<Scan> {
        let index = segment.segment;
        if usize::from(index) >= SEGMENT_COUNT {
            // The codec refuses these; stay total for hand-built segments.
            return None;
        }
        match self.state {
            State::Collecting {
                seq,
                mask,
                next,
                disordered,
            } if seq == segment.seq => {
                let bit = 1u16 << index;
                let disordered = disordered || mask & bit != 0 || index != next;
                self.store(segment);
                let mask = mask | bit;
                if mask != FULL {
                    self.state = State::Collecting {
                        seq,
                        mask,
                        next: index.saturating_add(1),
                        disordered,
                    };
                    return None;
                }
                self.state = State::Idle;
                if disordered {
                    self.faults.out_of_order = self.faults.out_of_order.wrapping_add(1);
                    return None;
                }
                self.last_used = Some(seq);
                Some(Scan {
                    seq,
                    ranges_mm: self.ranges_mm,
                })
            }
            State::Collecting { .. } => {
                if index == 0 {
                    self.faults.incomplete = self.faults.incomplete.wrapping_add(1);
                    self.start(segment);
                } else {
                    self.faults.mixed = self.faults.mixed.wrapping_add(1);
                    self.state = State::Discarding { seq: segment.seq };
                }
                None
            }
            State::Discarding { seq } if seq == segment.seq && index != 0 => None,
            State::Idle | State::Discarding { .. } => {
                if index == 0 && self.last_used != Some(segment.seq) {
                    self.start(segment);
                } else {
                    if self.last_used == Some(segment.seq) {
                        self.faults.out_of_order = self.faults.out_of_order.wrapping_add(1);
                    } else {
                        self.faults.incomplete = self.faults.incomplete.wrapping_add(1);
                    }
                    self.state = State::Discarding { seq: segment.seq };
                }
                None
            }
        }
    }

    fn start(&mut self, segment: &LidarSegment) {
        self.ranges_mm = [0; N_RAYS];
        self.store(segment);
        self.state = State::Collecting {
            seq: segment.seq,
            mask: 1 << segment.segment,
            next: segment.segment + 1,
            disordered: segment.segment != 0,
        };
    }

    fn store(&mut self, segment: &LidarSegment) {
        let first = segment.first_ray();
        if let Some(slot) = self.ranges_mm.get_mut(first..first + RAYS_PER_SEGMENT) {
            slot.copy_from_slice(&segment.ranges_mm);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(seq: u8) -> [LidarSegment; SEGMENT_COUNT] {
        let mut ranges = [0.0f32; N_RAYS];
        for (i, r) in ranges.iter_mut().enumerate() {
            *r = 0.2 + 0.1 * i as f32 + f32::from(seq) * 0.001;
        }
        LidarSegment::split_scan(seq, &ranges)
    }

    fn feed(asm: &mut ScanAssembler, segs: &[LidarSegment]) -> Option<Scan> {
        let mut out = None;
        for s in segs {
            if let Some(scan) = asm.push(s) {
                assert!(out.is_none(), "two scans from one feed");
                out = Some(scan);
            }
        }
        out
    }

    #[test]
    fn complete_in_order_scans_are_used() {
        let mut asm = ScanAssembler::new();
        for seq in [0u8, 1, 2, 255, 0] {
            let segs = scan(seq);
            let got = feed(&mut asm, &segs).expect("scan");
            assert_eq!(got.seq, seq);
            for s in &segs {
                assert_eq!(
                    &got.ranges_mm[s.first_ray()..s.first_ray() + 3],
                    &s.ranges_mm
                );
            }
        }
        assert_eq!(asm.faults(), AssemblyFaults::default());
    }

    #[test]
    fn mixed_sequence_scan_is_never_used() {
        let mut asm = ScanAssembler::new();
        let a = scan(10);
        let b = scan(11);
        let mut mixed = a;
        mixed[4..].copy_from_slice(&b[4..]);
        assert_eq!(feed(&mut asm, &mixed), None);
        assert_eq!(
            asm.faults(),
            AssemblyFaults {
                mixed: 1,
                ..Default::default()
            }
        );
        // The next scan is used again.
        assert_eq!(feed(&mut asm, &scan(12)).map(|s| s.seq), Some(12));
        assert_eq!(asm.faults().total(), 1);
    }

    #[test]
    fn single_foreign_segment_spoils_the_scan() {
        let mut asm = ScanAssembler::new();
        let mut segs = scan(3);
        segs[7].seq = 4;
        assert_eq!(feed(&mut asm, &segs), None);
        assert_eq!(asm.faults().mixed, 1);
        assert_eq!(feed(&mut asm, &scan(4)).map(|s| s.seq), Some(4));
    }

    #[test]
    fn dropped_segment_is_counted_incomplete_when_the_next_scan_starts() {
        let mut asm = ScanAssembler::new();
        let segs = scan(1);
        let mut lossy = segs.to_vec();
        lossy.remove(3);
        assert_eq!(feed(&mut asm, &lossy), None);
        assert_eq!(feed(&mut asm, &scan(2)).map(|s| s.seq), Some(2));
        assert_eq!(
            asm.faults(),
            AssemblyFaults {
                incomplete: 1,
                ..Default::default()
            }
        );
        // A lost last segment: same.
        assert_eq!(feed(&mut asm, &scan(3)[..7]), None);
        assert_eq!(feed(&mut asm, &scan(4)).map(|s| s.seq), Some(4));
        assert_eq!(asm.faults().incomplete, 2);
    }

    #[test]
    fn out_of_order_and_duplicate_segments_are_never_used() {
        let mut asm = ScanAssembler::new();
        let mut segs = scan(7);
        segs.swap(2, 5);
        assert_eq!(feed(&mut asm, &segs), None);
        assert_eq!(asm.faults().out_of_order, 1);
        let segs = scan(8);
        let mut dup = segs.to_vec();
        dup.insert(3, segs[2]);
        assert_eq!(feed(&mut asm, &dup), None);
        assert_eq!(asm.faults().out_of_order, 2);
        // Replaying a scan that was used is not a new scan.
        assert_eq!(feed(&mut asm, &scan(9)).map(|s| s.seq), Some(9));
        assert_eq!(feed(&mut asm, &scan(9)), None);
        assert_eq!(asm.faults().out_of_order, 3);
        assert_eq!(feed(&mut asm, &scan(10)).map(|s| s.seq), Some(10));
    }

    #[test]
    fn joining_mid_scan_waits_for_the_next_head() {
        let mut asm = ScanAssembler::new();
        assert_eq!(feed(&mut asm, &scan(5)[3..]), None);
        assert_eq!(asm.faults().incomplete, 1);
        assert_eq!(feed(&mut asm, &scan(6)).map(|s| s.seq), Some(6));
    }

    /// A segment whose ranges say which scan and segment they belong to.
    fn tagged(seq: u8, segment: u8) -> LidarSegment {
        let tag = u16::from(seq) * 8 + u16::from(segment);
        LidarSegment {
            seq,
            segment,
            ranges_mm: [tag; 3],
        }
    }

    proptest::proptest! {
        /// Whatever the stream (segments of a few sequence numbers, any order, drops, repeats),
        /// a scan that comes out holds the 8 segments of its own sequence number, each in its
        /// place; and a clean scan after any stream is always used.
        #[test]
        fn only_whole_single_sequence_scans_come_out(
            stream in proptest::collection::vec((0u8..4, 0u8..8), 0..200),
            clean_seq in 4u8..8,
        ) {
            let mut asm = ScanAssembler::new();
            for (seq, segment) in stream {
                if let Some(scan) = asm.push(&tagged(seq, segment)) {
                    for (ray, &mm) in scan.ranges_mm.iter().enumerate() {
                        proptest::prop_assert_eq!(mm, u16::from(scan.seq) * 8 + (ray / 3) as u16);
                    }
                }
            }
            let mut out = None;
            for segment in 0..8 {
                out = out.or(asm.push(&tagged(clean_seq, segment)));
            }
            proptest::prop_assert_eq!(out.map(|s| s.seq), Some(clean_seq));
        }
    }

    #[test]
    fn ranges_in_metres() {
        let mut asm = ScanAssembler::new();
        let got = feed(&mut asm, &scan(0)).unwrap();
        let m = got.ranges_m();
        assert_eq!(m[0], 0.2);
        assert_eq!(m[23], 2.5);
    }
}
