//! The demo run's MCAP file, read back with the `mcap` crate's reader: every channel present,
//! the message counts as planned, every message decoded (protobuf through the SDK's types, the
//! state as JSON) with what it should carry.
//! Leaves a copy at `$CARGO_TARGET_TMPDIR/mcap_demo.mcap` for `.ci/check_mcap.py`.

mod common;
use common::mcap_demo::{write_demo, DemoCounts};
use demae::output::mcap::{
    McapError, McapLogger, McapOptions, TestState, TOPIC_CRACKS, TOPIC_CRACKS_SNAPSHOT,
    TOPIC_EVENTS, TOPIC_LOCATED, TOPIC_LOG, TOPIC_MEMBRANE, TOPIC_PARTICLES, TOPIC_PLATENS,
    TOPIC_SENSORS, TOPIC_STATE, TOPIC_TF,
};
use foxglove::messages::{FrameTransform, Log, SceneUpdate};
use foxglove::Decode;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn demo_path() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mcap_demo.mcap")
}

#[test]
fn demo_file_reads_back_with_every_channel_and_count() {
    let path = demo_path();
    let summary = write_demo(&path).expect("write demo");
    println!("demo MCAP written to {}", path.display());
    println!("{summary:#?}");
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(summary.file_bytes, Some(bytes.len() as u64));

    // Summary section with statistics, chunk indexes, zstd chunks.
    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    let stats = s.stats.as_ref().expect("statistics");
    assert!(!s.chunk_indexes.is_empty(), "chunk indexes");
    assert!(s.chunk_indexes.iter().all(|c| c.compression == "zstd"));
    assert_eq!(s.metadata_indexes.len(), 1, "one metadata record");

    let expected: BTreeMap<&str, u64> = [
        (TOPIC_PARTICLES, DemoCounts::PARTICLES),
        (TOPIC_MEMBRANE, DemoCounts::MEMBRANE),
        (TOPIC_PLATENS, DemoCounts::PLATENS),
        (TOPIC_STATE, DemoCounts::STATE),
        (TOPIC_CRACKS, DemoCounts::CRACK_BATCHES),
        (TOPIC_CRACKS_SNAPSHOT, DemoCounts::CRACK_SNAPSHOTS),
        (TOPIC_EVENTS, DemoCounts::EVENTS),
        (TOPIC_LOCATED, DemoCounts::LOCATED),
        (TOPIC_SENSORS, DemoCounts::SENSORS),
        (TOPIC_LOG, DemoCounts::LOG),
        (TOPIC_TF, DemoCounts::TF),
    ]
    .into_iter()
    .collect();

    // Channels and their schemas as declared in the summary: the SDK's protobuf schemas, and
    // our JSON one for the state.
    let mut topics: BTreeMap<String, (String, String)> = BTreeMap::new();
    for ch in s.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        if ch.topic == TOPIC_STATE {
            assert_eq!(ch.message_encoding, "json");
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(schema.name, "dem.TestState");
        } else {
            assert_eq!(ch.message_encoding, "protobuf", "{}", ch.topic);
            assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
            assert!(!schema.data.is_empty(), "{}: a FileDescriptorSet", ch.topic);
        }
        topics.insert(ch.topic.clone(), (schema.name.clone(), ch.topic.clone()));
    }
    assert_eq!(
        topics.keys().map(String::as_str).collect::<Vec<_>>(),
        expected.keys().copied().collect::<Vec<_>>()
    );
    let by_id: BTreeMap<u16, String> = s
        .channels
        .iter()
        .map(|(id, c)| (*id, c.topic.clone()))
        .collect();
    let stat_counts: BTreeMap<&str, u64> = stats
        .channel_message_counts
        .iter()
        .map(|(id, n)| (by_id[id].as_str(), *n))
        .collect();
    assert_eq!(stat_counts, expected, "statistics record");

    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut crack_cylinders = 0u64;
    let mut last_snapshot = 0u64;
    let mut last_log_time = 0u64;
    let mut tensile_red = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        *counts.entry(topic.clone()).or_default() += 1;
        assert!(
            m.log_time >= last_log_time || topic == TOPIC_TF,
            "log time goes forward"
        );
        last_log_time = last_log_time.max(m.log_time);
        match m.channel.schema.as_ref().unwrap().name.as_str() {
            "foxglove.SceneUpdate" => {
                let v = SceneUpdate::decode(&m.data[..])
                    .unwrap_or_else(|e| panic!("{topic}: not a SceneUpdate: {e}"));
                assert!(v.deletions.is_empty(), "{topic}");
                assert_eq!(v.entities.len(), 1, "{topic}");
                for e in &v.entities {
                    assert_eq!(e.frame_id, "specimen");
                    let ts = e.timestamp.expect("entity timestamp").total_nanos();
                    assert_eq!(ts, m.log_time, "{topic}: entity timestamp = log time");
                    let sim_t: f64 = e
                        .metadata
                        .iter()
                        .find(|kv| kv.key == "sim_time_s")
                        .expect("sim_time_s metadata")
                        .value
                        .parse()
                        .unwrap();
                    // Default mapping: 1 ms simulated = 1 s of log time.
                    assert!(
                        (sim_t * 1e12 - m.log_time as f64).abs() < 2.0,
                        "{topic}: {sim_t} vs {}",
                        m.log_time
                    );
                    for sp in &e.spheres {
                        assert!(sp.pose.is_some() && sp.size.is_some() && sp.color.is_some());
                    }
                    for c in &e.cylinders {
                        assert!(c.pose.is_some() && c.size.is_some() && c.color.is_some());
                    }
                    if topic == TOPIC_CRACKS {
                        let life = e.lifetime.unwrap_or_default();
                        assert_eq!((life.sec(), life.nsec()), (0, 0), "cracks stay");
                        crack_cylinders += e.cylinders.len() as u64;
                        tensile_red += e
                            .cylinders
                            .iter()
                            .filter(|c| c.color.unwrap().r > 0.5)
                            .count();
                    }
                    if topic == TOPIC_CRACKS_SNAPSHOT {
                        last_snapshot = e.cylinders.len() as u64;
                    }
                    if topic == TOPIC_PARTICLES {
                        assert_eq!(e.spheres.len(), 400);
                    }
                    if topic == TOPIC_MEMBRANE {
                        let tri = &e.triangles[0];
                        assert_eq!(tri.indices.len(), 3 * 320);
                        assert_eq!(tri.points.len(), 176);
                    }
                    if topic == TOPIC_LOCATED {
                        assert_eq!(e.lines[0].points.len(), 2);
                    }
                    if topic == TOPIC_SENSORS {
                        assert_eq!(e.cylinders.len(), 6);
                        assert_eq!(e.texts.len(), 6);
                    }
                }
            }
            "foxglove.Log" => {
                let v = Log::decode(&m.data[..]).expect("a Log");
                assert!(v.message.starts_with("[t = "), "{}", v.message);
                assert_eq!(v.name, "demae");
                assert!(v.timestamp.is_some());
            }
            "foxglove.FrameTransform" => {
                let v = FrameTransform::decode(&m.data[..]).expect("a FrameTransform");
                assert_eq!(v.parent_frame_id, "world");
                assert_eq!(v.child_frame_id, "specimen");
                assert_eq!(v.rotation.unwrap().w, 1.0);
            }
            "dem.TestState" => {
                let v: Value = serde_json::from_slice(&m.data)
                    .unwrap_or_else(|e| panic!("{topic}: not JSON: {e}"));
                for k in [
                    "timestamp",
                    "sim_time_s",
                    "axial_strain",
                    "deviatoric_stress_mpa",
                    "tensile_cracks",
                    "shear_cracks",
                    "ae_rate_per_s",
                ] {
                    assert!(v.get(k).is_some(), "state: missing {k}: {v}");
                }
                assert!(v.get("bond_energy_j").is_none(), "NaN fields are left out");
            }
            other => panic!("unexpected schema {other}"),
        }
    }
    let counts: BTreeMap<&str, u64> = counts.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(counts, expected);
    assert_eq!(crack_cylinders, DemoCounts::CRACKS, "each crack once");
    assert_eq!(
        last_snapshot,
        DemoCounts::CRACKS,
        "the last snapshot has them all"
    );
    assert_eq!(tensile_red as u64, DemoCounts::CRACKS * 2 / 3);
    assert_eq!(summary.cracks, DemoCounts::CRACKS);
    assert_eq!(summary.message_count, expected.values().sum::<u64>());
}

#[test]
fn bad_input_is_an_error_or_a_counted_skip_never_a_panic() {
    let dir = std::env::temp_dir().join(format!("demae-mcap-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.mcap");
    let mut log = McapLogger::create(&path, McapOptions::default()).unwrap();
    // Length mismatch and bad time: errors.
    let e = log
        .log_particles(0.0, &[[0.0; 3]; 2], &[1e-3], &[], "f")
        .unwrap_err();
    assert!(
        matches!(
            e,
            McapError::LengthMismatch {
                what: "particle radii",
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(
        log.log_state(f64::NAN, &TestState::default()),
        Err(McapError::BadTime { .. })
    ));
    assert!(matches!(
        log.log_state(-1.0, &TestState::default()),
        Err(McapError::BadTime { .. })
    ));
    assert!(matches!(
        log.log_platens(0.0, 0.1, 0.0, 0.025),
        Err(McapError::InvalidInput { .. })
    ));
    let e = log
        .log_membrane(0.0, &[[0.0; 3]; 3], &[[0, 1, 3]])
        .unwrap_err();
    assert!(e.to_string().contains("triangle 0"), "{e}");
    let e = log
        .log_membrane(0.0, &[[0.0, f64::NAN, 0.0]], &[])
        .unwrap_err();
    assert!(e.to_string().contains("vertex 0"), "{e}");
    // NaN particles and cracks: skipped, counted, one warning each.
    let pos = [[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0], [0.01, 0.0, 0.0]];
    assert!(log
        .log_particles(0.0, &pos, &[1e-3, 1e-3, -1.0], &[0.0, 1.0, f64::NAN], "f")
        .unwrap());
    // Within the scene interval: not written.
    assert!(!log.log_particles(1e-5, &pos, &[1e-3; 3], &[], "f").unwrap());
    let crack = |id, normal| demae::output::CrackGlyph {
        id,
        position: [0.0; 3],
        normal,
        radius: 1e-3,
        tensile: false,
    };
    let n = log
        .log_cracks(
            1e-4,
            &[
                crack(1, [0.0, 0.0, 0.0]),
                crack(2, [1.0, 0.0, 0.0]),
                crack(2, [1.0, 0.0, 0.0]),
            ],
        )
        .unwrap();
    assert_eq!(n, 1);
    let bad_create = McapLogger::create(dir.join("no/such/dir/x.mcap"), McapOptions::default());
    let msg = bad_create.err().unwrap().to_string();
    assert!(msg.contains("no/such/dir"), "{msg}");
    let opts = McapOptions {
        time_scale: 0.0,
        ..McapOptions::default()
    };
    assert!(matches!(
        McapLogger::create(dir.join("y.mcap"), opts),
        Err(McapError::InvalidOption {
            name: "time_scale",
            ..
        })
    ));
    let s = log.finish().unwrap();
    assert_eq!(s.skipped.particles, 2);
    assert_eq!(s.skipped.glyphs, 1);
    assert_eq!(s.skipped.duplicate_cracks, 1);
    assert_eq!(s.skipped.scene_frames, 1);
    assert_eq!(s.messages["/log"], 2, "one warning per kind of skip");
    std::fs::remove_dir_all(&dir).ok();
}
