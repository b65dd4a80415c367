//! Sequence fields decoded with a bound: a message whose sequence claims more elements than
//! the largest mission allows is refused after that many, before the rest is read.

use argus_core::config::{MAX_GRID_SIDE, MAX_TARGETS, MAX_UAVS};
use argus_core::maps::{TILE, TILE_CELLS};
use serde::de::{Deserialize, Deserializer, Error, SeqAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;

/// Tiles of the largest grid.
pub const MAX_TILES: usize = (MAX_GRID_SIDE as usize / TILE as usize).pow(2);
/// Stamps of the largest grid.
pub const MAX_STAMPS: usize = MAX_TILES * TILE_CELLS;
/// Sightings in one delta or sensing message.
pub const MAX_SIGHTINGS: usize = 1 << 20;
/// Peers (deltas in an inbox).
pub const MAX_PEERS: usize = MAX_UAVS as usize;
/// Targets (positions in a target-states message).
pub const MAX_TARGET_STATES: usize = MAX_TARGETS as usize;
/// Bytes of a mission configuration's JSON.
pub const MAX_CONFIG_JSON: usize = 1 << 20;
/// Bytes of the tags of a message to every node.
pub const MAX_TAG_BYTES: usize = (MAX_UAVS as usize + 1) * argus_auth::TAG_LEN;

struct Bounded<T>(usize, PhantomData<T>);

impl<'de, T: Deserialize<'de>> Visitor<'de> for Bounded<T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence of at most {} elements", self.0)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let hint = seq.size_hint().unwrap_or(0);
        if hint > self.0 {
            return Err(A::Error::invalid_length(hint, &self));
        }
        let mut v = Vec::with_capacity(hint.min(4096));
        while let Some(x) = seq.next_element()? {
            if v.len() == self.0 {
                return Err(A::Error::invalid_length(v.len() + 1, &self));
            }
            v.push(x);
        }
        Ok(v)
    }
}

fn seq<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
    max: usize,
) -> Result<Vec<T>, D::Error> {
    d.deserialize_seq(Bounded(max, PhantomData))
}

macro_rules! bounded {
    ($($name:ident: $max:expr),*) => {$(
        #[doc = concat!("A sequence of at most `", stringify!($max), "` elements.")]
        pub fn $name<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
            d: D,
        ) -> Result<Vec<T>, D::Error> {
            seq(d, $max)
        }
    )*};
}

bounded!(
    tiles: MAX_TILES,
    stamps: MAX_STAMPS,
    sightings: MAX_SIGHTINGS,
    peers: MAX_PEERS,
    targets: MAX_TARGET_STATES,
    tags: MAX_TAG_BYTES
);

/// A string of at most [`MAX_CONFIG_JSON`] bytes.
pub fn config_json<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let s = String::deserialize(d)?;
    if s.len() > MAX_CONFIG_JSON {
        return Err(D::Error::invalid_length(
            s.len(),
            &format!("a configuration of at most {MAX_CONFIG_JSON} bytes").as_str(),
        ));
    }
    Ok(s)
}
