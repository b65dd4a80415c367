//! The wire types on the wire: CDR through RustDDS's serializer, sizes as the runtime counts
//! them, and a round trip.

use argus_core::{Action, MapDelta, Mission, MissionConfig};
use argus_msgs::{InboxMsg, MapTilesMsg};
use byteorder::LittleEndian;
use ros2_client::dds::rustdds::cdr_encoding;

fn deltas() -> Vec<MapTilesMsg> {
    let mut m = Mission::new(MissionConfig::default()).unwrap();
    let mut out = Vec::new();
    for t in 0..30u32 {
        m.step(&[Action::from_index((t % 9) as usize).unwrap(); 5]);
        let mut d = MapDelta::default();
        m.agents()[1].knowledge().delta_since(1, 0, t + 1, &mut d);
        out.push(MapTilesMsg::from_delta(9, &d));
    }
    out
}

#[test]
fn payload_bytes_is_the_cdr_size() {
    let all = deltas();
    assert!(all
        .iter()
        .any(|d| !d.target_sightings.is_empty() && !d.uav_sightings.is_empty()));
    for msg in all {
        let bytes = cdr_encoding::to_vec::<_, LittleEndian>(&msg).unwrap();
        // The 4-byte encapsulation header comes on top of the body.
        assert_eq!(
            bytes.len() + 4,
            msg.payload_bytes(),
            "{} tiles",
            msg.tile_ids.len()
        );
        let (back, _) = cdr_encoding::from_bytes::<MapTilesMsg, LittleEndian>(&bytes).unwrap();
        assert_eq!(back, msg);
    }
}

#[test]
fn an_inbox_survives_cdr() {
    let inbox = InboxMsg {
        mission_id: 9,
        uav: 3,
        step: 30,
        deltas: deltas().into_iter().take(3).collect(),
        auth: [7; 16],
    };
    let bytes = cdr_encoding::to_vec::<_, LittleEndian>(&inbox).unwrap();
    let (back, _) = cdr_encoding::from_bytes::<InboxMsg, LittleEndian>(&bytes).unwrap();
    assert_eq!(back, inbox);
}

#[test]
fn a_sequence_longer_than_the_largest_mission_allows_is_refused_while_decoding() {
    let msg = MapTilesMsg {
        stamps: vec![1; argus_msgs::bounded::MAX_STAMPS],
        ..MapTilesMsg::default()
    };
    let mut bytes = cdr_encoding::to_vec::<_, LittleEndian>(&msg).unwrap();
    cdr_encoding::from_bytes::<MapTilesMsg, LittleEndian>(&bytes).expect("at the bound");
    // One more stamp claimed (the length prefix of `stamps` follows the empty tile id and
    // mask sequences, at byte offset 40), and the bytes for it.
    let at = 40;
    let n = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!(n as usize, argus_msgs::bounded::MAX_STAMPS);
    bytes[at..at + 4].copy_from_slice(&(n + 1).to_le_bytes());
    bytes.splice(at + 4..at + 4, [0u8, 0]);
    let e = cdr_encoding::from_bytes::<MapTilesMsg, LittleEndian>(&bytes).unwrap_err();
    assert!(format!("{e}").contains("at most"), "{e}");
}
