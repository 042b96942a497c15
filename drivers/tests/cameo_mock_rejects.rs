//! The strict mock Cameo follows gpgl.md §11: one test per kind of wrong traffic it rejects, and the stream
//! behaviour (escapes, ETX framing, FIFO replies, look-ahead, status) it simulates.

use foldmold_drivers::gpgl::model;
use foldmold_drivers::mock::{MockCameo, MockConfig, MockUsbDevice, Violation};
use foldmold_drivers::usb::{BulkDevice, BulkError, UsbLink, EP_IN, EP_OUT};
use foldmold_drivers::Link;
use std::time::Duration;

const T: Duration = Duration::from_millis(200);

fn mock(name: &str) -> MockCameo {
    MockCameo::new(model::by_name(name).unwrap(), MockConfig::default())
}

fn send(
    link: &mut UsbLink<MockUsbDevice>,
    bytes: &[u8],
) -> Result<(), foldmold_drivers::LinkError> {
    link.write_all(bytes, T)
}

fn reply(link: &mut UsbLink<MockUsbDevice>) -> Vec<u8> {
    let mut buf = [0u8; 64];
    let n = link.read(&mut buf, T).unwrap();
    buf[..n].to_vec()
}

/// A correct setup and tool block for a Cameo 4.
const SETUP_C4: &[u8] =
    b"\x1b\x04TG1\x03FN0\x03TB50,0\x03\\0,0\x03Z6096,6096\x03J1\x03FX10,1\x03TJ0\x03!5,1\x03";
const END_C4: &[u8] = b"L0\x03\\0,0\x03M0,0\x03J0\x03FN0\x03TB50,0\x03";

/// Sends `bad` after a correct setup and returns the violations.
fn rejects(name: &str, setup: &[u8], bad: &[u8]) -> Vec<Violation> {
    let m = mock(name);
    let mut link = m.connect().unwrap();
    send(&mut link, setup).unwrap();
    assert_eq!(m.violations(), vec![], "the setup itself is fine");
    let r = send(&mut link, bad);
    assert!(
        r.is_err(),
        "{:?} must fail the transfer",
        String::from_utf8_lossy(bad)
    );
    m.violations()
}

#[test]
fn presents_a_silhouette_s_descriptors() {
    let m = mock("cameo3");
    let d = m.device().descriptor();
    assert_eq!((d.vendor, d.product), (0x0B4D, 0x112F));
    assert_eq!(d.interface0, (7, 1, 2));
    assert_eq!(d.bulk_endpoints, vec![0x01, 0x82]);
    assert_eq!(d.serial.as_deref(), Some("MOCK0001"));
    let a = MockCameo::new(
        model::by_name("cameo5-alpha").unwrap(),
        MockConfig::default(),
    )
    .device()
    .descriptor();
    assert_eq!((a.vendor, a.product), (0x3844, 0x0001));
}

#[test]
fn io_before_claiming_interface_0_is_rejected() {
    let m = mock("cameo4");
    let mut dev = m.device();
    assert!(matches!(
        dev.write_bulk(EP_OUT, b"\x1b\x05", T),
        Err(BulkError::Other(_))
    ));
    assert!(dev.read_bulk(EP_IN, &mut [0u8; 64], T).is_err());
    assert_eq!(
        m.violations(),
        vec![Violation::NotClaimed, Violation::NotClaimed]
    );
    dev.claim(0).unwrap();
    assert_eq!(dev.write_bulk(EP_OUT, b"\x1b\x05", T), Ok(2));
}

#[test]
fn transfers_to_other_endpoints_are_rejected() {
    let m = mock("cameo4");
    let mut dev = m.device();
    dev.claim(0).unwrap();
    assert!(dev.write_bulk(0x02, b"\x1b\x05", T).is_err());
    assert!(dev.read_bulk(0x81, &mut [0u8; 64], T).is_err());
    assert!(dev.write_bulk(EP_IN, b"\x1b\x05", T).is_err());
    assert_eq!(
        m.violations(),
        vec![
            Violation::WrongEndpoint(0x02),
            Violation::WrongEndpoint(0x81),
            Violation::WrongEndpoint(0x82)
        ]
    );
}

#[test]
fn non_ascii_bytes_are_rejected() {
    let v = rejects("cameo4", SETUP_C4, b"M100,\xc3\xa9200\x03");
    assert_eq!(
        v,
        vec![Violation::NonAscii {
            byte: 0xc3,
            command: "M100,".into()
        }]
    );
}

#[test]
fn unknown_commands_and_escapes_are_rejected() {
    assert_eq!(
        rejects("cameo4", b"", b"XY12\x03"),
        vec![Violation::UnknownCommand("XY12".into())]
    );
    assert_eq!(
        rejects("cameo4", b"", b"TB999\x03"),
        vec![Violation::UnknownCommand("TB999".into())]
    );
    assert_eq!(
        rejects("cameo4", b"", b"\x1b\x07"),
        vec![Violation::UnknownEscape(0x07)]
    );
    // ESC NAK (tool query) exists only on the Cameo 4 line; TJ likewise.
    assert_eq!(
        rejects("cameo3", b"", b"\x1b\x15"),
        vec![Violation::NotForModel("ESC 0x15".into())]
    );
    assert_eq!(
        rejects("cameo3", b"", b"TJ0\x03"),
        vec![Violation::NotForModel("TJ0".into())]
    );
    assert_eq!(
        rejects("cameo2", b"", b"J1\x03"),
        vec![Violation::NotForModel("J1".into())]
    );
    // An escape in the middle of a command is not framing any machine understands.
    assert_eq!(
        rejects("cameo4", b"", b"M10\x1b\x05,10\x03"),
        vec![Violation::EscapeInCommand("M10".into())]
    );
}

#[test]
fn malformed_numbers_are_rejected() {
    let bad = |cmd: &[u8]| match rejects("cameo4", SETUP_C4, cmd).as_slice() {
        [Violation::Malformed { .. }] => {}
        other => panic!("{:?}: {other:?}", String::from_utf8_lossy(cmd)),
    };
    bad(b"!5a,1\x03");
    bad(b"FX1.5,1\x03"); // settings are whole numbers
    bad(b"M10,20,30\x03"); // M takes one y,x pair
    bad(b"D10\x03");
    bad(b"M1.234,5\x03"); // at most two decimals
    bad(b"M,5\x03");
    bad(b"FF1,0\x03"); // FF takes start, end, holder
    bad(b"Z0,6096\x03"); // an empty clip window
}

#[test]
fn values_outside_the_model_s_ranges_are_rejected() {
    let range = |name: &str, cmd: &[u8], what: &str| match rejects(name, SETUP_C4_OR_C3(name), cmd)
        .as_slice()
    {
        [Violation::OutOfRange { what: w, .. }] => assert_eq!(w, what),
        other => panic!("{:?} on {name}: {other:?}", String::from_utf8_lossy(cmd)),
    };
    range("cameo3", b"!11,1\x03", "speed");
    range("cameo4", b"!31,1\x03", "speed");
    range("cameo4", b"!0,1\x03", "speed");
    range("cameo4", b"FX34,1\x03", "force");
    range("cameo4", b"FC47,1,1\x03", "blade offset");
    range("cameo4", b"TF11,1\x03", "AutoBlade depth");
    range("cameo4", b"TG5\x03", "mat");
    range("cameo4", b"Z70000,6096\x03", "y");
    range("cameo4", b"Z6096,6200\x03", "x");
    range("cameo4", b"J3\x03", "holder");
    // The same speed is fine on the Cameo 4 line, and force 40 on the 5 Alpha.
    let ok = mock("cameo4");
    send(&mut ok.connect().unwrap(), b"!30,1\x03FX33,1\x03").unwrap();
    let alpha = mock("cameo5-alpha");
    send(&mut alpha.connect().unwrap(), b"FX40,1\x03").unwrap();
    assert_eq!((ok.violations(), alpha.violations()), (vec![], vec![]));
}

#[allow(non_snake_case)]
fn SETUP_C4_OR_C3(name: &str) -> &'static [u8] {
    if name == "cameo3" {
        b"\x1b\x04TG1\x03FN0\x03TB50,0\x03\\0,0\x03Z6096,6096\x03J1\x03!5,1\x03FX10,1\x03"
    } else {
        SETUP_C4
    }
}

#[test]
fn moves_outside_the_clip_window_are_rejected() {
    let v = rejects("cameo4", SETUP_C4, b"M100,7000\x03");
    assert_eq!(
        v,
        vec![Violation::OutsideWindow {
            command: "M100,7000".into(),
            window_y: 6096,
            window_x: 6096
        }]
    );
}

#[test]
fn holder_2_on_a_one_holder_model_is_rejected() {
    let setup = b"\x1b\x04TG3\x03FN0\x03TB50,0\x03\\0,0\x03Z6096,4064\x03FX10,1\x03!5,1\x03";
    assert_eq!(
        rejects("portrait3", setup, b"J2\x03"),
        vec![Violation::SecondHolder("J2".into())]
    );
    assert_eq!(
        rejects("portrait3", setup, b"FX10,2\x03"),
        vec![Violation::SecondHolder("FX10,2".into())]
    );
    // Holder 2 is fine on a Cameo 4, and holder 0 (as PY sends) everywhere.
    let m = mock("cameo4");
    send(&mut m.connect().unwrap(), b"J2\x03FX10,2\x03!5,0\x03").unwrap();
    assert_eq!(m.violations(), vec![]);
}

#[test]
fn autoblade_depth_on_holder_2_is_rejected() {
    assert_eq!(
        rejects("cameo4", SETUP_C4, b"TF3,2\x03"),
        vec![Violation::DepthOnHolder2("TF3,2".into())]
    );
}

#[test]
fn permanent_calibration_writes_are_rejected() {
    assert_eq!(
        rejects("cameo4", b"", b"FB10,20\x03"),
        vec![Violation::Calibration("FB10,20".into())]
    );
    assert_eq!(
        rejects("cameo3", b"", b"TB72,0,0\x03"),
        vec![Violation::Calibration("TB72,0,0".into())]
    );
}

#[test]
fn data_before_the_setup_is_rejected() {
    match rejects("cameo4", b"", b"M100,100\x03").as_slice() {
        [Violation::DataBeforeSetup { missing, .. }] => {
            assert!(
                missing.contains("FN0")
                    && missing.contains("clip window")
                    && missing.contains("J1"),
                "{missing}"
            )
        }
        other => panic!("{other:?}"),
    }
    // Orientation and window, but no speed or force for the selected holder.
    match rejects(
        "cameo4",
        b"TG1\x03FN0\x03TB50,0\x03\\0,0\x03Z6096,6096\x03J2\x03",
        b"D100,100\x03",
    )
    .as_slice()
    {
        [Violation::DataBeforeSetup { missing, .. }] => {
            assert_eq!(missing, "the speed (!), the force (FX)")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_job_without_its_end_sequence_is_rejected() {
    // The session closes after the data.
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M100,100\x03D100,200\x03D200,200\x03").unwrap();
    drop(link);
    assert_eq!(m.violations(), vec![Violation::MissingEnd]);
    // A new job's setup starts before the last one ended.
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M100,100\x03D100,200\x03").unwrap();
    assert!(send(&mut link, b"TG1\x03").is_err());
    assert_eq!(
        m.violations(),
        vec![Violation::MissingEnd, Violation::MissingEnd]
    );
    // With the end sequence (or M… SO0) it is clean.
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M100,100\x03D100,200\x03").unwrap();
    send(&mut link, END_C4).unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M100,100\x03D100,200\x03M300,0\x03SO0\x03").unwrap();
    drop(link);
    assert_eq!(m.violations(), vec![]);
}

#[test]
fn the_stream_is_parsed_across_transfers_with_two_byte_escapes() {
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    // One job split at awkward places: inside numbers, between ESC and its second byte, several commands per
    // transfer; a status query in the middle.
    let mut job = SETUP_C4.to_vec();
    job.extend_from_slice(b"M100,100\x03D100,300\x03\x1b\x05D300,300\x03");
    job.extend_from_slice(END_C4);
    for piece in [
        &job[..3],
        &job[3..17],
        &job[17..60],
        &job[60..75],
        &job[75..],
    ] {
        send(&mut link, piece).unwrap();
    }
    let mut cuts = Vec::new();
    for _ in 0..200 {
        cuts = m.cuts();
        if m.is_idle() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(m.violations(), vec![]);
    assert_eq!(cuts.len(), 1);
    assert_eq!(cuts[0].points, vec![[5.0, 5.0], [15.0, 5.0], [15.0, 15.0]]);
    assert_eq!((cuts[0].speed, cuts[0].force, cuts[0].holder), (5, 10, 1));
    assert_eq!(reply(&mut link).len(), 2, "the status reply");
}

#[test]
fn replies_come_back_in_order_and_reads_time_out_when_none_is_queued() {
    let m = mock("cameo3");
    let mut link = m.connect().unwrap();
    send(&mut link, b"FG\x03TB71\x03\x1b\x05TC\x03").unwrap();
    assert_eq!(reply(&mut link), b"CAMEO 3 V1.60    \x03");
    assert_eq!(reply(&mut link), b"    0,    0\x03");
    assert_eq!(reply(&mut link), b"0\x03");
    assert_eq!(reply(&mut link), b"    0,    0\x03");
    assert_eq!(reply(&mut link), b"", "nothing queued: the read times out");
}

#[test]
fn the_last_command_is_held_until_another_arrives() {
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M100,100\x03D100,300\x03D300,300\x03").unwrap();
    std::thread::sleep(Duration::from_millis(50));
    // The last D is held back: only the first segment is cut.
    assert_eq!(m.cuts()[0].points, vec![[5.0, 5.0], [15.0, 5.0]]);
    send(&mut link, b"L0\x03").unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(
        m.cuts()[0].points,
        vec![[5.0, 5.0], [15.0, 5.0], [15.0, 15.0]]
    );
}

#[test]
fn status_reports_busy_no_media_and_paused() {
    let m = MockCameo::new(
        model::by_name("cameo4").unwrap(),
        MockConfig {
            time_scale: 1.0,
            ..MockConfig::default()
        },
    );
    let mut link = m.connect().unwrap();
    let status = |link: &mut UsbLink<MockUsbDevice>| {
        send(link, b"\x1b\x05").unwrap();
        reply(link)
    };
    assert_eq!(status(&mut link), b"0\x03");
    // A long move at real time keeps it busy.
    send(&mut link, SETUP_C4).unwrap();
    send(&mut link, b"M6000,6000\x03D0,0\x03L0\x03").unwrap();
    assert_eq!(status(&mut link), b"1\x03");
    m.set_panel_paused(true);
    assert_eq!(status(&mut link), b"3\x03");
    m.set_media(false);
    assert_eq!(status(&mut link), b"2\x03");
    // An AutoBlade depth change is busy time too.
    let m = MockCameo::new(
        model::by_name("cameo4").unwrap(),
        MockConfig {
            time_scale: 1.0,
            ..MockConfig::default()
        },
    );
    let mut link = m.connect().unwrap();
    send(&mut link, b"TF1,1\x03FN0\x03").unwrap();
    assert_eq!(status(&mut link), b"1\x03");
}

#[test]
fn a_full_buffer_stalls_the_transfer_until_the_timeout() {
    let m = MockCameo::new(
        model::by_name("cameo4").unwrap(),
        MockConfig {
            time_scale: 1.0,
            buffer_bytes: 64,
            ..MockConfig::default()
        },
    );
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap_or(());
    let r = link.write_all(
        b"M6000,6000\x03D0,0\x03D6000,6000\x03D0,0\x03D6000,6000\x03D0,0\x03D6000,6000\x03",
        Duration::from_millis(30),
    );
    assert!(
        matches!(r, Err(foldmold_drivers::LinkError::WriteTimeout(_))),
        "{r:?}"
    );
    assert!(m.stalls() >= 1);
}

#[test]
fn unplugging_at_a_chosen_byte_ends_the_session() {
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    m.unplug_after(10);
    let r = send(&mut link, SETUP_C4);
    assert!(
        matches!(r, Err(foldmold_drivers::LinkError::Disconnected(_))),
        "{r:?}"
    );
    assert!(matches!(
        link.read(&mut [0u8; 64], T),
        Err(foldmold_drivers::LinkError::Disconnected(_))
    ));
    assert_eq!(
        m.received().len(),
        3,
        "ESC EOT, TG1 and FN0 arrived before the plug was pulled"
    );
    assert!(m.connect().is_err());
    m.replug();
    assert!(m.connect().is_ok());
    assert_eq!(m.violations(), vec![]);
}

#[test]
fn a_later_tool_block_must_start_with_l0() {
    let v = rejects("cameo4", SETUP_C4, b"M100,100\x03D100,200\x03J2\x03");
    assert_eq!(v, vec![Violation::ToolBlockWithoutL0("J2".into())]);
    let m = mock("cameo4");
    let mut link = m.connect().unwrap();
    send(&mut link, SETUP_C4).unwrap();
    send(
        &mut link,
        b"M100,100\x03D100,200\x03L0\x03J2\x03FX10,2\x03!5,2\x03M300,300\x03D300,400\x03",
    )
    .unwrap();
    send(&mut link, END_C4).unwrap();
    assert_eq!(m.violations(), vec![]);
}
