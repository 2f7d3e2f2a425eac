//! The real ROS1 bags (`robot_data/cut_C/cut_C_R.bag`, format 2.0, uncompressed chunks),
//! read with the `rosbag` crate: the operator's Cartesian velocity commands
//! (`/j2n6s300_driver/in/cartesian_velocity`, `kinova_msgs/PoseVelocity`, six little-endian
//! f32), the joint states (`/j2n6s300_driver/out/joint_state`, `sensor_msgs/JointState`:
//! header, names, then f64 positions, velocities and efforts; the first six joints are the
//! arm) and the firmware's joint reference (`/j2n6s300_driver/out/joint_command`,
//! `kinova_msgs/JointAngles`, seven f32 in degrees). [`write_bag`] writes the same topics in
//! the same format (used by the tests, and to hand synthetic cuts to ROS tools).

use rosbag::{ChunkRecord, MessageRecord, RosBag};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Topic of the operator's commands.
pub const COMMAND_TOPIC: &str = "/j2n6s300_driver/in/cartesian_velocity";
/// Topic of the joint states.
pub const JOINT_STATE_TOPIC: &str = "/j2n6s300_driver/out/joint_state";
/// Topic of the firmware's joint reference (`kinova_msgs/JointAngles`, degrees): the joint
/// angles the arm's controller commands to its actuators (`getAngularCommand()`).
pub const JOINT_COMMAND_TOPIC: &str = "/j2n6s300_driver/out/joint_command";

/// One joint-state message.
#[derive(Clone, Debug, PartialEq)]
pub struct JointState {
    /// Header stamp, s (bag clock).
    pub time_s: f64,
    /// Arm joint positions, rad.
    pub position_rad: [f64; 6],
    /// Arm joint velocities, rad/s (denormals read as 0).
    pub velocity_rad_per_s: [f64; 6],
    /// Arm joint torques, N·m.
    pub effort_nm: [f64; 6],
}

/// What a cutting bag holds for replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bag {
    /// Commanded tool twists `[vx, vy, vz, wx, wy, wz]` with their receive time, s.
    pub commands: Vec<(f64, [f64; 6])>,
    /// Joint states, in order.
    pub joint_states: Vec<JointState>,
    /// The firmware's joint reference `(receive time s, angles rad)`, in order (empty when
    /// the bag has no `joint_command` topic).
    pub joint_commands: Vec<(f64, [f64; 6])>,
}

/// A bag that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// Opening or mapping the file failed.
    #[error("{path}: cannot open as a ROS1 bag: {message}")]
    Open {
        /// The file.
        path: PathBuf,
        /// The reason.
        message: String,
    },
    /// A record or message is malformed.
    #[error("{path}: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn bytes(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.data.get(self.pos..self.pos.checked_add(n)?)?;
        self.pos += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        self.bytes(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64s(&mut self) -> Option<Vec<f64>> {
        let n = self.u32()? as usize;
        (0..n).map(|_| self.bytes(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))).collect()
    }
}

fn first6(v: &[f64]) -> Option<[f64; 6]> {
    v.get(..6).map(|s| [s[0], s[1], s[2], s[3], s[4], s[5]])
}

fn parse_joint_state(data: &[u8]) -> Option<JointState> {
    let mut r = Reader { data, pos: 0 };
    let _seq = r.u32()?;
    let (sec, nsec) = (r.u32()?, r.u32()?);
    let frame = r.u32()? as usize;
    r.bytes(frame)?;
    let names = r.u32()?;
    for _ in 0..names {
        let n = r.u32()? as usize;
        r.bytes(n)?;
    }
    let (p, v, e) = (r.f64s()?, r.f64s()?, r.f64s()?);
    let mut velocity = first6(&v)?;
    velocity.iter_mut().for_each(|x| {
        if x.abs() < 1e-30 {
            *x = 0.0
        }
    });
    Some(JointState { time_s: sec as f64 + nsec as f64 * 1e-9, position_rad: first6(&p)?, velocity_rad_per_s: velocity, effort_nm: first6(&e)? })
}

fn parse_command(data: &[u8]) -> Option<[f64; 6]> {
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate() {
        let b = data.get(4 * k..4 * k + 4)?;
        *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64;
    }
    Some(out)
}

fn parse_joint_angles(data: &[u8]) -> Option<[f64; 6]> {
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate() {
        let b = data.get(4 * k..4 * k + 4)?;
        *o = (f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64).to_radians();
    }
    Some(out)
}

/// The fields `name=value` of a record header (or of a connection record's data).
fn fields(h: &[u8]) -> Result<Vec<(&[u8], &[u8])>, String> {
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < h.len() {
        let len = h.get(pos..pos + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize).ok_or("a header field length is cut off")?;
        let f = h.get(pos + 4..pos + 4 + len).ok_or_else(|| format!("a header field of {len} bytes runs past its header"))?;
        let eq = f.iter().position(|&c| c == b'=').ok_or("a header field has no `=`")?;
        out.push((&f[..eq], &f[eq + 1..]));
        pos += 4 + len;
    }
    Ok(out)
}

fn u32_field(fs: &[(&[u8], &[u8])], name: &[u8]) -> Option<u64> {
    fs.iter().find(|(n, _)| *n == name).and_then(|(_, v)| match v.len() {
        4 => Some(u32::from_le_bytes([v[0], v[1], v[2], v[3]]) as u64),
        8 => Some(u64::from_le_bytes(v[..8].try_into().ok()?)),
        _ => None,
    })
}

/// Walks the records of `data` (a file after its magic line, or a chunk's data): every record's
/// header and data must lie inside it and every header field inside its header. Calls `each`
/// with the header fields, the data and the record's offset.
fn walk<'a>(data: &'a [u8], base: usize, mut each: impl FnMut(&[(&'a [u8], &'a [u8])], &'a [u8], usize) -> Result<(), String>) -> Result<(), String> {
    let mut pos = 0;
    let len32 = |at: usize| data.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    while pos < data.len() {
        let off = base + pos;
        let hl = len32(pos).ok_or_else(|| format!("the record at byte {off} is cut off (its header length is missing)"))?;
        let header = data.get(pos + 4..pos + 4 + hl).ok_or_else(|| format!("the record at byte {off} is cut off: its {hl}-byte header runs past the end"))?;
        let dl = len32(pos + 4 + hl).ok_or_else(|| format!("the record at byte {off} is cut off (its data length is missing)"))?;
        let body = data.get(pos + 8 + hl..pos + 8 + hl + dl).ok_or_else(|| format!("the record at byte {off} is cut off: its {dl} bytes of data run past the end"))?;
        let fs = fields(header).map_err(|e| format!("the record at byte {off}: {e}"))?;
        each(&fs, body, off)?;
        pos += 8 + hl + dl;
    }
    Ok(())
}

/// Checks the structure of a ROS1 bag (format 2.0) before any decoding, so that a truncated or
/// corrupt file is an error naming what is wrong rather than a crash of the reader.
pub fn check_structure(bytes: &[u8]) -> Result<(), String> {
    const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
    if !bytes.starts_with(MAGIC) {
        return Err("not a ROS1 bag of format 2.0 (the file does not start with `#ROSBAG V2.0`)".into());
    }
    let (mut index_pos, mut chunk_count, mut chunks) = (None, None, 0u64);
    walk(&bytes[MAGIC.len()..], MAGIC.len(), |fs, body, off| {
        let op = fs.iter().find(|(n, _)| *n == b"op").and_then(|(_, v)| v.first().copied()).ok_or_else(|| format!("the record at byte {off} has no `op` field"))?;
        match op {
            0x03 => {
                index_pos = u32_field(fs, b"index_pos");
                chunk_count = u32_field(fs, b"chunk_count");
            }
            0x05 => {
                chunks += 1;
                let compression = fs.iter().find(|(n, _)| *n == b"compression").map(|(_, v)| *v).unwrap_or(b"none");
                if compression != b"none" {
                    return Err(format!("the chunk at byte {off} is compressed ({}); only uncompressed bags are read", String::from_utf8_lossy(compression)));
                }
                walk(body, off, |inner, data, ioff| {
                    let op = inner.iter().find(|(n, _)| *n == b"op").and_then(|(_, v)| v.first().copied()).ok_or_else(|| format!("the record at byte {ioff} has no `op` field"))?;
                    if op == 0x07 {
                        fields(data).map_err(|e| format!("the connection record at byte {ioff}: {e}"))?;
                    }
                    Ok(())
                })?;
            }
            0x07 => {
                fields(body).map_err(|e| format!("the connection record at byte {off}: {e}"))?;
            }
            _ => {}
        }
        Ok(())
    })?;
    let index_pos = index_pos.ok_or("no bag header record with an `index_pos`")?;
    if index_pos > bytes.len() as u64 {
        return Err(format!("truncated: the index starts at byte {index_pos} but the file has {} bytes", bytes.len()));
    }
    if let Some(n) = chunk_count {
        if chunks < n {
            return Err(format!("truncated: the bag header announces {n} chunks, the file holds {chunks}"));
        }
    }
    Ok(())
}

/// Reads the commands, joint states and firmware joint reference of a bag. The file's structure
/// is checked first ([`check_structure`]): a truncated or corrupt bag is an error.
pub fn read_bag(path: &Path) -> Result<Bag, BagError> {
    let bytes = std::fs::read(path).map_err(|e| BagError::Open { path: path.to_path_buf(), message: e.to_string() })?;
    check_structure(&bytes).map_err(|message| BagError::Malformed { path: path.to_path_buf(), message })?;
    drop(bytes);
    let bag = RosBag::new(path).map_err(|e| BagError::Open { path: path.to_path_buf(), message: e.to_string() })?;
    let bad = |message: String| BagError::Malformed { path: path.to_path_buf(), message };
    let mut topics: BTreeMap<u32, String> = BTreeMap::new();
    let mut out = Bag::default();
    for record in bag.chunk_records() {
        let record = record.map_err(|e| bad(format!("chunk record: {e}")))?;
        let ChunkRecord::Chunk(chunk) = record else { continue };
        for msg in chunk.messages() {
            match msg.map_err(|e| bad(format!("message record: {e}")))? {
                MessageRecord::Connection(c) => {
                    topics.insert(c.id, c.topic.to_string());
                }
                MessageRecord::MessageData(m) => match topics.get(&m.conn_id).map(String::as_str) {
                    Some(COMMAND_TOPIC) => {
                        let cmd = parse_command(m.data).ok_or_else(|| bad(format!("{COMMAND_TOPIC}: message of {} bytes, expected 24", m.data.len())))?;
                        out.commands.push((m.time as f64 * 1e-9, cmd));
                    }
                    Some(JOINT_COMMAND_TOPIC) => {
                        let q = parse_joint_angles(m.data).ok_or_else(|| bad(format!("{JOINT_COMMAND_TOPIC}: message of {} bytes, expected 28", m.data.len())))?;
                        out.joint_commands.push((m.time as f64 * 1e-9, q));
                    }
                    Some(JOINT_STATE_TOPIC) => {
                        out.joint_states.push(parse_joint_state(m.data).ok_or_else(|| bad(format!("{JOINT_STATE_TOPIC}: truncated sensor_msgs/JointState of {} bytes", m.data.len())))?);
                    }
                    _ => {}
                },
            }
        }
    }
    Ok(out)
}

fn field(name: &str, value: &[u8]) -> Vec<u8> {
    let mut f = ((name.len() + 1 + value.len()) as u32).to_le_bytes().to_vec();
    f.extend_from_slice(name.as_bytes());
    f.push(b'=');
    f.extend_from_slice(value);
    f
}

fn record(header: &[Vec<u8>], data: &[u8]) -> Vec<u8> {
    let h: Vec<u8> = header.concat();
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend_from_slice(data);
    r
}

fn time_bytes(t_s: f64) -> Vec<u8> {
    let sec = t_s.floor().max(0.0) as u32;
    let nsec = ((t_s - sec as f64) * 1e9).round().min(999_999_999.0) as u32;
    [sec.to_le_bytes(), nsec.to_le_bytes()].concat()
}

/// Writes `bag` as a ROS1 bag (format 2.0, one uncompressed chunk, no index section).
pub fn write_bag(path: &Path, bag: &Bag) -> std::io::Result<()> {
    let conn = |id: u32, topic: &str, tp: &str, md5: &str, def: &str| {
        let data: Vec<u8> = [field("topic", topic.as_bytes()), field("type", tp.as_bytes()), field("md5sum", md5.as_bytes()), field("message_definition", def.as_bytes())].concat();
        record(&[field("op", &[0x07]), field("conn", &id.to_le_bytes()), field("topic", topic.as_bytes())], &data)
    };
    let mut chunk = conn(
        0,
        COMMAND_TOPIC,
        "kinova_msgs/PoseVelocity",
        "37cb696ff239fbcc6aa4a04f7318d9da",
        "float32 twist_linear_x\nfloat32 twist_linear_y\nfloat32 twist_linear_z\nfloat32 twist_angular_x\nfloat32 twist_angular_y\nfloat32 twist_angular_z\n",
    );
    chunk.extend(conn(1, JOINT_STATE_TOPIC, "sensor_msgs/JointState", "3066dcd76a6cfaef579bd0f34173e9fd", "Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"));
    for (t, c) in &bag.commands {
        let data: Vec<u8> = c.iter().flat_map(|v| (*v as f32).to_le_bytes()).collect();
        chunk.extend(record(&[field("op", &[0x02]), field("conn", &0u32.to_le_bytes()), field("time", &time_bytes(*t))], &data));
    }
    for (seq, js) in bag.joint_states.iter().enumerate() {
        let mut d = (seq as u32).to_le_bytes().to_vec();
        d.extend(time_bytes(js.time_s));
        d.extend(0u32.to_le_bytes());
        d.extend(6u32.to_le_bytes());
        for j in 1..=6 {
            let name = format!("j2n6s300_joint_{j}");
            d.extend((name.len() as u32).to_le_bytes());
            d.extend(name.as_bytes());
        }
        for arr in [&js.position_rad, &js.velocity_rad_per_s, &js.effort_nm] {
            d.extend(6u32.to_le_bytes());
            d.extend(arr.iter().flat_map(|v| v.to_le_bytes()));
        }
        chunk.extend(record(&[field("op", &[0x02]), field("conn", &1u32.to_le_bytes()), field("time", &time_bytes(js.time_s))], &d));
    }
    let conn_count: u32 = if bag.joint_commands.is_empty() { 2 } else { 3 };
    if !bag.joint_commands.is_empty() {
        chunk.extend(conn(
            2,
            JOINT_COMMAND_TOPIC,
            "kinova_msgs/JointAngles",
            "bf16c4e5154848a0767d1aaab0a4796b",
            "float32 joint1\nfloat32 joint2\nfloat32 joint3\nfloat32 joint4\nfloat32 joint5\nfloat32 joint6\nfloat32 joint7\n",
        ));
        for (t, q) in &bag.joint_commands {
            let data: Vec<u8> = q.iter().map(|v| v.to_degrees()).chain(std::iter::once(0.0)).flat_map(|v| (v as f32).to_le_bytes()).collect();
            chunk.extend(record(&[field("op", &[0x02]), field("conn", &2u32.to_le_bytes()), field("time", &time_bytes(*t))], &data));
        }
    }
    let chunk_record = record(&[field("op", &[0x05]), field("compression", b"none"), field("size", &(chunk.len() as u32).to_le_bytes())], &chunk);
    let version = b"#ROSBAG V2.0\n";
    // The bag header record is padded to 4096 bytes, as rosbag writes it.
    let header_fields =
        |index_pos: u64| [field("op", &[0x03]), field("index_pos", &index_pos.to_le_bytes()), field("conn_count", &conn_count.to_le_bytes()), field("chunk_count", &1u32.to_le_bytes())];
    let hlen: usize = header_fields(0).iter().map(Vec::len).sum();
    let pad = 4096 - 4 - hlen - 4;
    let index_pos = (version.len() + 4096 + chunk_record.len()) as u64;
    let mut out = version.to_vec();
    out.extend(record(&header_fields(index_pos), &vec![b' '; pad]));
    out.extend(chunk_record);
    crate::io::write_atomic(path, &out)
}
