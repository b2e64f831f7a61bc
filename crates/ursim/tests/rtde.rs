//! RTDE server on loopback: raw-bytes handshake, recipes with real type strings, NOT_FOUND,
//! IN_USE, streaming, register round trips, v1, garbage.

mod common;

use std::io::Write;
use std::time::Duration;

use common::*;
use evade_ur::rtde::wire::{
    ClientPackage, DataType, FieldType, ServerPackage, Value, decode_values, encode_values,
};
use evade_ursim::ProgramOrigin;
use evade_ursim::registers::{RegisterId, RegisterValue};

#[test]
fn raw_bytes_handshake_version_and_recipe_types() {
    let sim = start_default();
    let mut s = connect(sim.ports().rtde);
    // V: request protocol 2 → accepted
    s.write_all(&[0x00, 0x05, b'V', 0x00, 0x02]).unwrap();
    assert_eq!(read_raw_package(&mut s), vec![0x00, 0x04, b'V', 0x01]);
    // v: URControl version 5.11.1.108318
    s.write_all(&[0x00, 0x03, b'v']).unwrap();
    let mut expected = vec![0x00, 19, b'v'];
    for x in [5u32, 11, 1, 108318] {
        expected.extend_from_slice(&x.to_be_bytes());
    }
    assert_eq!(read_raw_package(&mut s), expected);
    // O (v2): frequency + names; an unknown name is NOT_FOUND and the recipe id 0
    let mut payload = 500.0f64.to_be_bytes().to_vec();
    payload.extend_from_slice(b"actual_q,timestamp,no_such_variable");
    let mut pkg = vec![0, 0, b'O'];
    pkg.extend_from_slice(&payload);
    let len = pkg.len() as u16;
    pkg[..2].copy_from_slice(&len.to_be_bytes());
    s.write_all(&pkg).unwrap();
    let reply = read_raw_package(&mut s);
    assert_eq!(&reply[2..], b"O\x00VECTOR6D,DOUBLE,NOT_FOUND");
    // the same without the unknown name: id 1, the real type strings
    let mut payload = 500.0f64.to_be_bytes().to_vec();
    payload.extend_from_slice(b"actual_q,timestamp,robot_mode,runtime_state,joint_mode,actual_digital_input_bits,output_bit_register_64,elbow_position");
    let mut pkg = vec![0, 0, b'O'];
    pkg.extend_from_slice(&payload);
    let len = pkg.len() as u16;
    pkg[..2].copy_from_slice(&len.to_be_bytes());
    s.write_all(&pkg).unwrap();
    let reply = read_raw_package(&mut s);
    assert_eq!(
        &reply[2..],
        b"O\x01VECTOR6D,DOUBLE,INT32,UINT32,VECTOR6INT32,UINT64,BOOL,VECTOR3D"
    );
    // S: start → accepted, then data packages with recipe id 1 and 48+8+4+4+24+8+1+24 bytes
    s.write_all(&[0x00, 0x03, b'S']).unwrap();
    assert_eq!(read_raw_package(&mut s), vec![0x00, 0x04, b'S', 0x01]);
    let data = read_raw_package(&mut s);
    assert_eq!(data[2], b'U');
    assert_eq!(data[3], 1);
    assert_eq!(data.len(), 4 + 48 + 8 + 4 + 4 + 24 + 8 + 1 + 24);
    // robot_mode RUNNING (7), runtime_state STOPPED (1)
    assert_eq!(&data[4 + 56..4 + 60], &7i32.to_be_bytes());
    assert_eq!(&data[4 + 60..4 + 64], &1u32.to_be_bytes());
    // P: pause → accepted (data packages may still be in flight before the reply)
    s.write_all(&[0x00, 0x03, b'P']).unwrap();
    loop {
        let p = read_raw_package(&mut s);
        if p[2] == b'P' {
            assert_eq!(p, vec![0x00, 0x04, b'P', 0x01]);
            break;
        }
        assert_eq!(p[2], b'U');
    }
    sim.stop();
}

#[test]
fn unsupported_protocol_version_is_refused_and_v1_works() {
    let sim = start_default();
    let mut r = Rtde::connect(sim.ports().rtde);
    r.send(&ClientPackage::RequestProtocolVersion(3));
    assert_eq!(
        r.recv_reply(),
        ServerPackage::ProtocolVersionAccepted(false)
    );
    // still v1: outputs without frequency, reply without recipe id, data without recipe id
    r.send(&ClientPackage::SetupOutputs {
        frequency: None,
        variables: vec!["timestamp".into(), "actual_q".into()],
    });
    assert_eq!(
        r.recv_reply(),
        ServerPackage::SetupOutputs {
            recipe_id: None,
            types: vec![
                FieldType::Known(DataType::Double),
                FieldType::Known(DataType::Vector6d)
            ]
        }
    );
    r.send(&ClientPackage::Start);
    assert_eq!(r.recv_reply(), ServerPackage::Started(true));
    let mut last = -1.0;
    for _ in 0..10 {
        let ServerPackage::Data { recipe_id, values } = r.recv_reply() else {
            panic!("not data")
        };
        assert_eq!(recipe_id, None);
        let v = decode_values(&[DataType::Double, DataType::Vector6d], &values).unwrap();
        let Value::Double(t) = v[0] else { panic!() };
        assert!(t > last, "timestamps increase");
        // v1 streams at 125 Hz: every 4th tick of the 500 Hz controller
        assert!(((t / 0.008) - (t / 0.008).round()).abs() < 1e-6, "t = {t}");
        last = t;
    }
    sim.stop();
}

#[test]
fn timestamps_follow_the_controller_clock_at_500_hz() {
    let sim = start_default();
    let mut r = Rtde::connect(sim.ports().rtde);
    r.negotiate_v2();
    r.send(&ClientPackage::SetupOutputs {
        frequency: Some(500.0),
        variables: vec!["timestamp".into()],
    });
    let ServerPackage::SetupOutputs {
        recipe_id: Some(id),
        ..
    } = r.recv_reply()
    else {
        panic!()
    };
    assert_eq!(id, 1);
    r.send(&ClientPackage::Start);
    assert_eq!(r.recv_reply(), ServerPackage::Started(true));
    let mut last = None;
    for _ in 0..200 {
        let ServerPackage::Data { recipe_id, values } = r.recv_reply() else {
            panic!()
        };
        assert_eq!(recipe_id, Some(1));
        let Value::Double(t) = decode_values(&[DataType::Double], &values).unwrap()[0] else {
            panic!()
        };
        let ticks = t / 0.002;
        assert!(
            (ticks - ticks.round()).abs() < 1e-6,
            "timestamp {t} is a whole tick"
        );
        if let Some(l) = last {
            assert!(t > l);
        }
        last = Some(t);
    }
    sim.stop();
}

/// The reply to START precedes every data package of the recipe, by construction: read strictly
/// (the very next package after START must be the reply), over many connections and
/// pause/start cycles at 500 Hz, with both cores kept busy by spinning threads.
#[test]
fn start_reply_always_precedes_the_first_data_package_under_load() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let sim = start_default();
    let stop = Arc::new(AtomicBool::new(false));
    let load: Vec<_> = (0..3)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    for _connection in 0..40 {
        let mut r = Rtde::connect(sim.ports().rtde);
        r.negotiate_v2();
        r.send(&ClientPackage::SetupOutputs {
            frequency: Some(500.0),
            variables: vec!["timestamp".into(), "actual_q".into()],
        });
        let ServerPackage::SetupOutputs { .. } = r.recv_reply() else {
            panic!("no SetupOutputs reply")
        };
        for _cycle in 0..5 {
            r.send(&ClientPackage::Start);
            // strictly the next package, not the next reply
            assert_eq!(r.recv(), ServerPackage::Started(true));
            let ServerPackage::Data { recipe_id, .. } = r.recv_reply() else {
                panic!("no data after START")
            };
            assert_eq!(recipe_id, Some(1));
            r.send(&ClientPackage::Pause);
            // data already on its way may precede the PAUSE reply; nothing follows it
            loop {
                match r.recv_reply() {
                    ServerPackage::Paused(true) => break,
                    ServerPackage::Data { .. } => continue,
                    other => panic!("unexpected {other:?} before PAUSE reply"),
                }
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    for t in load {
        t.join().unwrap();
    }
    sim.stop();
}

#[test]
fn input_registers_in_use_and_round_trip_through_urscript() {
    let sim = start_default();
    let mut a = Rtde::connect(sim.ports().rtde);
    a.negotiate_v2();
    a.send(&ClientPackage::SetupInputs {
        variables: vec![
            "input_int_register_24".into(),
            "input_double_register_24".into(),
        ],
    });
    let ServerPackage::SetupInputs { recipe_id, types } = a.recv_reply() else {
        panic!()
    };
    assert_eq!(recipe_id, 1);
    assert_eq!(
        types,
        vec![
            FieldType::Known(DataType::Int32),
            FieldType::Known(DataType::Double)
        ]
    );
    // a second client claiming one of them gets IN_USE and recipe id 0; an unknown input NOT_FOUND
    let mut b = Rtde::connect(sim.ports().rtde);
    b.negotiate_v2();
    b.send(&ClientPackage::SetupInputs {
        variables: vec![
            "input_int_register_25".into(),
            "input_double_register_24".into(),
        ],
    });
    assert_eq!(
        b.recv_reply(),
        ServerPackage::SetupInputs {
            recipe_id: 0,
            types: vec![FieldType::Known(DataType::Int32), FieldType::InUse]
        }
    );
    b.send(&ClientPackage::SetupInputs {
        variables: vec!["actual_q".into()],
    });
    assert_eq!(
        b.recv_reply(),
        ServerPackage::SetupInputs {
            recipe_id: 0,
            types: vec![FieldType::NotFound]
        }
    );
    // a URScript program copies input → output registers
    let id = sim
        .controller()
        .run_program(
            "def echo():\n  while True:\n    write_output_integer_register(24, read_input_integer_register(24) + 1)\n    write_output_float_register(24, read_input_float_register(24) * 2)\n    sync()\n  end\nend\n",
            ProgramOrigin::Api,
        )
        .unwrap();
    a.send(&ClientPackage::Data {
        recipe_id: 1,
        values: encode_values(&[Value::Int32(41), Value::Double(1.25)]),
    });
    b.send(&ClientPackage::SetupOutputs {
        frequency: Some(500.0),
        variables: vec![
            "output_int_register_24".into(),
            "output_double_register_24".into(),
        ],
    });
    let ServerPackage::SetupOutputs {
        recipe_id: Some(out_id),
        ..
    } = b.recv_reply()
    else {
        panic!()
    };
    b.send(&ClientPackage::Start);
    assert_eq!(b.recv_reply(), ServerPackage::Started(true));
    let mut seen = false;
    for _ in 0..500 {
        let ServerPackage::Data { recipe_id, values } = b.recv_reply() else {
            panic!()
        };
        assert_eq!(recipe_id, Some(out_id));
        let v = decode_values(&[DataType::Int32, DataType::Double], &values).unwrap();
        if v == vec![Value::Int32(42), Value::Double(2.5)] {
            seen = true;
            break;
        }
    }
    assert!(seen, "output registers never showed the program's result");
    // when the owner leaves, the register is free again
    drop(a);
    assert!(
        sim.controller().wait_program(id, TIMEOUT).is_some(),
        "input client loss stops the program"
    );
    let mut c = Rtde::connect(sim.ports().rtde);
    c.negotiate_v2();
    let mut ok = false;
    for _ in 0..100 {
        c.send(&ClientPackage::SetupInputs {
            variables: vec!["input_double_register_24".into()],
        });
        if let ServerPackage::SetupInputs { recipe_id, .. } = c.recv_reply()
            && recipe_id != 0
        {
            ok = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(ok, "register still IN_USE after its owner disconnected");
    assert_eq!(
        sim.controller().register(RegisterId::InputInt(24)),
        Some(RegisterValue::Int(41))
    );
    sim.stop();
}

#[test]
fn garbage_truncated_and_oversized_packages_do_not_hurt_the_server() {
    let sim = start_default();
    let addr = sim.ports().rtde;
    // garbage header: size below 3 → the server says why and closes; next client fine
    let mut s = connect(addr);
    s.write_all(&[0x00, 0x01, 0xff, 1, 2, 3]).unwrap();
    let _ = std::io::Read::read(&mut s, &mut [0u8; 512]);
    // unknown type byte
    let mut s = connect(addr);
    s.write_all(&[0x00, 0x04, b'Z', 0]).unwrap();
    drop(s);
    // a maximal (64 KiB) package of a known type with a nonsense payload: answered, not fatal
    let mut s = connect(addr);
    let mut big = vec![0xff, 0xff, b'I'];
    big.extend(std::iter::repeat_n(b'x', 0xffff - 3));
    s.write_all(&big).unwrap();
    let reply = read_raw_package(&mut s);
    assert!(reply[2] == b'I' || reply[2] == b'M');
    // truncated package then hang-up
    let mut s = connect(addr);
    s.write_all(&[0x00, 0x20, b'O', 1, 2]).unwrap();
    drop(s);
    // random bytes from many clients
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for _ in 0..20 {
        let mut s = connect(addr);
        let n = rng.random_range(1..2000);
        let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let _ = s.write_all(&bytes);
    }
    // the server still works
    let mut r = Rtde::connect(addr);
    r.negotiate_v2();
    r.send(&ClientPackage::GetUrcontrolVersion);
    assert!(matches!(r.recv_reply(), ServerPackage::UrcontrolVersion(_)));
    sim.stop();
}

#[test]
fn every_output_variable_is_served_with_its_announced_type() {
    let sim = start_default();
    let snap = sim.controller().snapshot();
    for (name, info) in evade_ur::rtde::vars::FIXED_VARIABLES {
        if info.readable {
            let v = evade_ursim::output_value(name, &snap, sim.controller());
            assert_eq!(v.data_type(), info.data_type, "{name}");
        }
    }
    for name in evade_ur::rtde::vars::ur_rtde_receive_default_recipe() {
        let info = evade_ur::rtde::vars::variable(&name).unwrap();
        assert_eq!(
            evade_ursim::output_value(&name, &snap, sim.controller()).data_type(),
            info.data_type
        );
    }
    sim.stop();
}
