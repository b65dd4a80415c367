//! Tags on the wire (docs/security.md): a message's tag is the [`Key::tag`] of its CDR
//! encoding with the tag field cleared, under the key of the node at its other end.

use crate::WireError;
use argus_auth::{Key, TAG_LEN};
use serde::Serialize;

/// A message that carries one tag, under the key of the node it goes to or comes from.
pub trait Authenticated: Serialize {
    /// Its ROS 2 type name, bound into the tag so that a tag of one type fits no other.
    const KIND: &'static str;
    /// Its tag field.
    fn tag_mut(&mut self) -> &mut [u8; TAG_LEN];
}

/// The CDR body (little endian, as on the wire) that a tag covers, encoded into a buffer of
/// this thread's and written at once (the encoder writes each element on its own).
pub(crate) fn write_body<M: Serialize>(msg: &M, w: &mut dyn std::io::Write) {
    thread_local! {
        static BUF: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    BUF.with_borrow_mut(|buf| {
        buf.clear();
        cdr_encoding::to_writer::<_, byteorder::LittleEndian, _>(&mut *buf, msg)
            .expect("a wire message encodes into memory");
        w.write_all(buf).expect("a MAC takes any bytes");
    });
}

/// Tags `msg` under `key`.
pub fn seal<M: Authenticated>(msg: &mut M, key: &Key) {
    *msg.tag_mut() = [0; TAG_LEN];
    let t = key.tag(M::KIND, |w| write_body(msg, w));
    *msg.tag_mut() = t;
}

/// Checks the tag of `msg`, which claims to be from or for `whom`, under that node's `key`.
/// On failure: [`WireError::Field`] on `auth` (counted as forged).
pub fn check<M: Authenticated>(msg: &mut M, key: &Key, whom: &str) -> Result<(), WireError> {
    let tag = std::mem::take(msg.tag_mut());
    let ok = key.verify(M::KIND, |w| write_body(msg, w), &tag);
    *msg.tag_mut() = tag;
    if ok {
        Ok(())
    } else {
        Err(forged(whom))
    }
}

/// The error for a tag that does not verify.
pub fn forged(whom: &str) -> WireError {
    WireError::Field {
        field: "auth",
        value: "a tag that does not verify".to_owned(),
        allowed: format!("a tag under {whom}'s mission key (forged, replayed from another mission, or sent by another node)"),
    }
}

macro_rules! authenticated {
    ($($t:ty => $kind:literal),*) => {$(
        impl Authenticated for $t {
            const KIND: &'static str = $kind;
            fn tag_mut(&mut self) -> &mut [u8; TAG_LEN] {
                &mut self.auth
            }
        }
    )*};
}

authenticated!(
    crate::MapTilesMsg => "argus_msgs/msg/MapTiles",
    crate::SensingMsg => "argus_msgs/msg/Sensing",
    crate::UavActionMsg => "argus_msgs/msg/UavAction",
    crate::InboxMsg => "argus_msgs/msg/Inbox",
    crate::TargetStatesMsg => "argus_msgs/msg/TargetStates",
    crate::MissionMetricsMsg => "argus_msgs/msg/MissionMetrics"
);
