//! The vector formats (firmware-demo-m7's `vectors` module) byte for byte, their refusals, and
//! the in-memory bus, on the host (the firmware crate itself only builds for the Cortex-M7).

use embedded_can::Frame as _;
use embedded_can::nb::Can as _;
use firmware_demo_m7::memcan::{BusFrame, MemoryCan};
use firmware_demo_m7::vectors::{
    FrameRecord, Frames, StateRecord, VectorError, frames_header, parse_states, states_header,
};
use policy_core::Pose;

#[test]
fn frame_record_bytes() {
    let frame = BusFrame::from_raw(0x210, false, false, &[1, 2, 3]).unwrap();
    let r = FrameRecord {
        t_us: 0x0102_0304,
        frame,
    };
    let bytes = r.encode();
    assert_eq!(
        bytes,
        [
            4, 3, 2, 1, 0x10, 0x02, 0, 0, 3, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0
        ]
    );
    assert_eq!(FrameRecord::decode(&bytes), Ok(r));
    let ext = BusFrame::from_raw(0x1ABC_DEF0, true, false, &[]).unwrap();
    let bytes = FrameRecord {
        t_us: 0,
        frame: ext,
    }
    .encode();
    assert_eq!(&bytes[4..9], &[0xF0, 0xDE, 0xBC, 0x1A | 0x20, 0]);
    let remote = BusFrame::from_raw(0x200, false, true, &[0; 8]).unwrap();
    let bytes = FrameRecord {
        t_us: 0,
        frame: remote,
    }
    .encode();
    assert_eq!(&bytes[4..9], &[0x00, 0x02, 0, 0x40, 8]);
    let back = FrameRecord::decode(&bytes).unwrap().frame;
    assert!(back.is_remote_frame() && back.data().is_empty() && back.dlc() == 8);
}

#[test]
fn malformed_frame_records_are_refused() {
    let good = FrameRecord {
        t_us: 7,
        frame: BusFrame::from_raw(0x80, false, false, &[9; 8]).unwrap(),
    }
    .encode();
    let mut bad = good;
    bad[8] = 9; // 9 data bytes
    assert_eq!(FrameRecord::decode(&bad), Err(VectorError::RecordMalformed));
    let mut bad = good;
    bad[19] = 1; // padding
    assert_eq!(FrameRecord::decode(&bad), Err(VectorError::RecordMalformed));
    let mut bad = good;
    bad[5] = 0x08; // 0x800 does not fit 11 bits
    assert_eq!(FrameRecord::decode(&bad), Err(VectorError::RecordMalformed));
    let mut bad = good;
    bad[8] = 2; // unused data bytes must be zero
    assert_eq!(FrameRecord::decode(&bad), Err(VectorError::RecordMalformed));
}

#[test]
fn files_check_magic_version_and_length() {
    let rec = FrameRecord {
        t_us: 1,
        frame: BusFrame::from_raw(0x220, false, false, &[0; 8]).unwrap(),
    }
    .encode();
    let mut file = frames_header(1, 1).to_vec();
    file.extend(rec);
    file.extend(rec);
    let frames = Frames::parse(&file).unwrap();
    assert_eq!((frames.rx().len(), frames.tx().len()), (1, 1));
    assert_eq!(
        Frames::parse(&file[..file.len() - 1]).unwrap_err(),
        VectorError::LengthMismatch
    );
    let mut v1 = file.clone();
    v1[4] = 1;
    assert_eq!(
        Frames::parse(&v1).unwrap_err(),
        VectorError::UnsupportedVersion
    );
    assert_eq!(Frames::parse(b"TB3S").unwrap_err(), VectorError::BadMagic);

    let s = StateRecord {
        ranges: core::array::from_fn(|i| i as f32 * 0.125),
        pose: Pose {
            x: 1.5,
            y: -2.0,
            yaw: 0.25,
        },
        goal: (0.5, -0.75),
        action: 3,
        fresh: true,
    };
    let bytes = s.encode();
    assert_eq!(&bytes[4..8], &0.125f32.to_le_bytes());
    assert_eq!(&bytes[96..100], &1.5f32.to_le_bytes());
    assert_eq!(&bytes[112..120], &[0, 0, 0x40, 0xBF, 3, 1, 0, 0]);
    let mut file = states_header(1).to_vec();
    file.extend(bytes);
    let got: Vec<_> = parse_states(&file).unwrap().collect();
    assert_eq!(got, [Ok(s)]);
    // `fresh` is a flag: any other value is a malformed record.
    let mut bad = file.clone();
    bad[file.len() - 3] = 2;
    assert_eq!(
        parse_states(&bad).unwrap().next(),
        Some(Err(VectorError::RecordMalformed))
    );
    assert!(parse_states(&file[..file.len() - 4]).is_err());
}

#[test]
fn memory_can_is_a_fifo_with_a_bounded_transmit_queue() {
    let mut can = MemoryCan::<2, 1>::default();
    let a = BusFrame::from_raw(1, false, false, &[1]).unwrap();
    let b = BusFrame::from_raw(2, false, false, &[2]).unwrap();
    can.rx.push_back(a).unwrap();
    can.rx.push_back(b).unwrap();
    assert_eq!(can.rx.push_back(a), Err(a));
    assert_eq!(can.receive().ok(), Some(a));
    assert_eq!(can.receive().ok(), Some(b));
    assert!(matches!(can.receive(), Err(nb::Error::WouldBlock)));
    assert!(can.transmit(&a).is_ok());
    assert!(matches!(can.transmit(&b), Err(nb::Error::WouldBlock)));
    assert_eq!(can.tx.pop_front(), Some(a));
}
