//! `world_node --record FILE.mcap`: every topic of the mission, as CDR with each type's
//! `ros2msg` schema, in an MCAP file that `ros2 bag info/play` and Foxglove open.

use crate::std_types::RosType;
use anyhow::{Context as _, Result};
use byteorder::LittleEndian;
use mcap::records::MessageHeader;
use ros2_client::dds::rustdds::cdr_encoding;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The CDR encapsulation header of little-endian plain CDR.
const CDR_LE: [u8; 4] = [0, 1, 0, 0];

/// An open MCAP recording.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, (u16, u32)>,
    messages: u64,
}

impl Recorder {
    /// Creates `path` (uncompressed chunks, so any MCAP reader opens it).
    pub fn create(path: &Path) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .create(BufWriter::new(file))
            .with_context(|| format!("cannot start the MCAP file {}", path.display()))?;
        Ok(Self {
            path: path.to_owned(),
            writer,
            channels: HashMap::new(),
            messages: 0,
        })
    }

    /// Appends `msg` on `topic`, stamped `nanos` (wall clock, ns since the epoch).
    pub fn record<T: RosType + Serialize>(
        &mut self,
        topic: &str,
        msg: &T,
        nanos: u64,
    ) -> Result<()> {
        let (channel, seq) = match self.channels.get_mut(topic) {
            Some((c, s)) => {
                *s += 1;
                (*c, *s)
            }
            None => {
                let schema = self
                    .writer
                    .add_schema(T::TYPE, "ros2msg", T::schema().as_bytes())?;
                let channel = self
                    .writer
                    .add_channel(schema, topic, "cdr", &BTreeMap::new())?;
                self.channels.insert(topic.to_owned(), (channel, 0));
                (channel, 0)
            }
        };
        let mut data = CDR_LE.to_vec();
        data.extend(cdr_encoding::to_vec::<_, LittleEndian>(msg).context("cannot encode CDR")?);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: seq,
                log_time: nanos,
                publish_time: nanos,
            },
            &data,
        )?;
        self.messages += 1;
        Ok(())
    }

    /// Writes the summary and closes the file; returns the messages written.
    pub fn finish(mut self) -> Result<u64> {
        self.writer
            .finish()
            .with_context(|| format!("cannot finish {}", self.path.display()))?;
        Ok(self.messages)
    }
}
