//! Writing MCAP recordings that ROS 2 tools read: each topic a channel of CDR messages with its type's
//! `ros2msg` schema, as rosbag2's MCAP storage writes them, so that Foxglove, RViz (through rosbag2) and the
//! Python readers decode them without vpush.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use crate::msgs::RosMessage;
use crate::RosError;

/// An MCAP file being written.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    schemas: HashMap<&'static str, u16>,
    sequence: u32,
}

impl Recorder {
    /// Starts a recording at `path` (replacing a file there).
    pub fn create(path: &Path) -> Result<Self, RosError> {
        let file = File::create(path)
            .map_err(|e| RosError::Recording(format!("cannot write {}: {e}", path.display())))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("vpush ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))?;
        Ok(Self {
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            sequence: 0,
        })
    }

    /// Writes `message` on `topic` at `log_time_nanos`.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: &str,
        log_time_nanos: u64,
        message: &M,
    ) -> Result<(), RosError> {
        let channel = match self.channels.get(topic) {
            Some(c) => *c,
            None => {
                let schema = match self.schemas.get(M::TYPE) {
                    Some(s) => *s,
                    None => {
                        let s = self.writer.add_schema(
                            M::TYPE,
                            "ros2msg",
                            M::definition().as_bytes(),
                        )?;
                        self.schemas.insert(M::TYPE, s);
                        s
                    }
                };
                let metadata = std::collections::BTreeMap::from([(
                    "offered_qos_profiles".to_string(),
                    String::new(),
                )]);
                let c = self.writer.add_channel(schema, topic, "cdr", &metadata)?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_nanos,
            publish_time: log_time_nanos,
        };
        self.writer
            .write_to_known_channel(&header, &message.to_cdr())?;
        Ok(())
    }

    /// Finishes the file (its summary and index).
    pub fn finish(mut self) -> Result<(), RosError> {
        self.writer.finish()?;
        Ok(())
    }
}
