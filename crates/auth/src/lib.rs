//! Mission credentials (docs/security.md).
//!
//! A mission has a name and a 256-bit master key that only `world_node` holds. Every other
//! node holds one key derived from it for its role: `uav_node` `i` the key of
//! [`Role::Uav`]`(i)`, `target_sim_node` the key of [`Role::TargetSim`]. A message between
//! the world and a node carries a tag, HMAC-SHA256 truncated to [`TAG_LEN`] bytes, under that
//! node's key; a message the world sends to every node carries one tag per role. A node can
//! thus neither forge the world's messages to another node nor speak as another node.

use hmac::{Hmac, Mac};
use sha2::Sha256;
use std::fmt;
use std::io::{Read, Write};
use std::path::Path;

/// Bytes of a message tag (HMAC-SHA256 truncated, as in RFC 4868's HMAC-SHA-256-128).
pub const TAG_LEN: usize = 16;

/// Bytes of a key.
pub const KEY_LEN: usize = 32;

/// The longest mission name.
pub const MAX_NAME_LEN: usize = 64;

type HmacSha256 = Hmac<Sha256>;

/// Why a key or a mission name was refused.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// A key file that cannot be read or written.
    #[error("key file {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// What failed (in the message, not a separate `source()`, so a printed chain says it once).
        reason: std::io::Error,
    },
    /// A key that is not 64 hexadecimal digits.
    #[error("key file {path}: must hold one key of {} hexadecimal digits", 2 * KEY_LEN)]
    Format {
        /// The file.
        path: String,
    },
    /// A mission name outside the allowed alphabet or length.
    #[error(
        "mission name {0:?}: must be 1..={MAX_NAME_LEN} characters of A-Z, a-z, 0-9, '_' and '-'"
    )]
    Name(String),
    /// The system's random source failed.
    #[error("cannot draw a key: {0}")]
    Random(String),
}

/// Checks a mission name: 1..=[`MAX_NAME_LEN`] characters of `[A-Za-z0-9_-]`.
pub fn check_mission_name(name: &str) -> Result<(), KeyError> {
    let ok = !name.is_empty()
        && name.len() <= MAX_NAME_LEN
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(KeyError::Name(name.to_owned()))
    }
}

/// A 256-bit secret key. Its `Debug` form does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Key([u8; KEY_LEN]);

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Key(..)")
    }
}

/// What a node's key is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// `uav_node` with this UAV id.
    Uav(u16),
    /// `target_sim_node`.
    TargetSim,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Uav(i) => write!(f, "uav_{i}"),
            Role::TargetSim => f.write_str("target_sim"),
        }
    }
}

/// Bounded reads: a key file is one line of 64 digits.
const MAX_KEY_FILE: u64 = 1024;

impl Key {
    /// A key from the given bytes.
    pub fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Self(bytes)
    }

    /// A fresh key from the operating system's random source.
    pub fn generate() -> Result<Self, KeyError> {
        let mut k = [0u8; KEY_LEN];
        getrandom::fill(&mut k).map_err(|e| KeyError::Random(e.to_string()))?;
        Ok(Self(k))
    }

    /// Reads a key file: 64 hexadecimal digits, surrounding white space allowed, at most
    /// 1 KiB read.
    pub fn read(path: &Path) -> Result<Self, KeyError> {
        let shown = path.display().to_string();
        let io = |reason| KeyError::Io {
            path: shown.clone(),
            reason,
        };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_KEY_FILE)
            .read_to_string(&mut text)
            .map_err(|_| KeyError::Format {
                path: shown.clone(),
            })?;
        let mut k = [0u8; KEY_LEN];
        hex::decode_to_slice(text.trim(), &mut k).map_err(|_| KeyError::Format { path: shown })?;
        Ok(Self(k))
    }

    /// Writes the key to a new file readable by its owner only (mode 0600); an existing file
    /// is not overwritten.
    pub fn write(&self, path: &Path) -> Result<(), KeyError> {
        let io = |reason| KeyError::Io {
            path: path.display().to_string(),
            reason,
        };
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut opts, 0o600);
        let mut f = opts.open(path).map_err(io)?;
        writeln!(f, "{}", hex::encode(self.0)).map_err(io)
    }

    /// The key of `role` in mission `name`, when `self` is the mission's master key.
    pub fn derive(&self, name: &str, role: Role) -> Key {
        let mut mac = self.mac();
        mac.update(b"argus mission key v1\0");
        mac.update(name.as_bytes());
        mac.update(b"\0");
        mac.update(role.to_string().as_bytes());
        Key(mac.finalize().into_bytes().into())
    }

    fn mac(&self) -> HmacSha256 {
        <HmacSha256 as Mac>::new_from_slice(&self.0).expect("HMAC takes keys of any length")
    }

    /// The tag of a message of type `kind` whose authenticated bytes `write` produces.
    pub fn tag(&self, kind: &str, write: impl FnOnce(&mut dyn Write)) -> [u8; TAG_LEN] {
        let full = self.message_mac(kind, write).finalize().into_bytes();
        let mut t = [0u8; TAG_LEN];
        t.copy_from_slice(&full[..TAG_LEN]);
        t
    }

    /// Whether `tag` is the tag of that message, compared in constant time.
    pub fn verify(&self, kind: &str, write: impl FnOnce(&mut dyn Write), tag: &[u8]) -> bool {
        tag.len() == TAG_LEN
            && self
                .message_mac(kind, write)
                .verify_truncated_left(tag)
                .is_ok()
    }

    /// The MAC over a message of type `kind` whose bytes `write` produces.
    fn message_mac(&self, kind: &str, write: impl FnOnce(&mut dyn Write)) -> HmacSha256 {
        let mut mac = self.mac();
        mac.update(kind.as_bytes());
        mac.update(b"\0");
        write(&mut mac);
        mac
    }
}

/// What `world_node` holds: the mission's name, its master key and every role's key.
#[derive(Clone, Debug)]
pub struct MissionKeys {
    name: String,
    uavs: Vec<Key>,
    target_sim: Key,
}

impl MissionKeys {
    /// The keys of mission `name` with `uavs` UAVs under `master`.
    pub fn derive(master: &Key, name: &str, uavs: u16) -> Result<Self, KeyError> {
        check_mission_name(name)?;
        Ok(Self {
            name: name.to_owned(),
            uavs: (0..uavs)
                .map(|i| master.derive(name, Role::Uav(i)))
                .collect(),
            target_sim: master.derive(name, Role::TargetSim),
        })
    }

    /// The mission's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The key of a role (`None` for a UAV id beyond the mission's).
    pub fn of(&self, role: Role) -> Option<&Key> {
        match role {
            Role::Uav(i) => self.uavs.get(usize::from(i)),
            Role::TargetSim => Some(&self.target_sim),
        }
    }

    /// Every role's key in tag order: the UAVs by id, then the target simulation (the order
    /// of the tags of a message to every node).
    pub fn all(&self) -> impl Iterator<Item = &Key> {
        self.uavs.iter().chain(std::iter::once(&self.target_sim))
    }

    /// Where a role's tag lies among the tags of a message to every node.
    pub fn slot(role: Role, uavs: usize) -> usize {
        match role {
            Role::Uav(i) => usize::from(i),
            Role::TargetSim => uavs,
        }
    }
}

/// The file names of a mission's key folder ([`write_key_folder`]): `world.key` (the master
/// key), `target_sim.key` and `uav_<i>.key`.
pub fn key_file(role: Option<Role>) -> String {
    match role {
        None => "world.key".to_owned(),
        Some(r) => format!("{r}.key"),
    }
}

/// Makes a fresh master key for mission `name` and writes it and every role's key to the new
/// folder `dir` (mode 0700, files 0600). Refuses an existing folder's key files.
pub fn write_key_folder(dir: &Path, name: &str, uavs: u16) -> Result<(), KeyError> {
    check_mission_name(name)?;
    let io = |reason| KeyError::Io {
        path: dir.display().to_string(),
        reason,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(io)?;
    }
    let master = Key::generate()?;
    master.write(&dir.join(key_file(None)))?;
    let keys = MissionKeys::derive(&master, name, uavs)?;
    keys.target_sim
        .write(&dir.join(key_file(Some(Role::TargetSim))))?;
    for (i, k) in keys.uavs.iter().enumerate() {
        k.write(&dir.join(key_file(Some(Role::Uav(i as u16)))))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(bytes: &[u8]) -> impl FnOnce(&mut dyn Write) + '_ {
        move |w| w.write_all(bytes).unwrap()
    }

    #[test]
    fn a_tag_verifies_only_for_its_key_kind_and_bytes() {
        let master = Key::from_bytes([7; KEY_LEN]);
        let a = master.derive("m", Role::Uav(0));
        let b = master.derive("m", Role::Uav(1));
        let t = a.tag("Kind", body(b"hello"));
        assert!(a.verify("Kind", body(b"hello"), &t));
        assert!(!b.verify("Kind", body(b"hello"), &t), "another role's key");
        assert!(
            !a.verify("Other", body(b"hello"), &t),
            "another message type"
        );
        assert!(!a.verify("Kind", body(b"hellO"), &t), "other bytes");
        assert!(!a.verify("Kind", body(b"hello"), &t[..8]), "a short tag");
        assert!(!a.verify("Kind", body(b"hello"), &[]), "no tag");
    }

    #[test]
    fn keys_depend_on_mission_name_and_role() {
        let master = Key::from_bytes([1; KEY_LEN]);
        assert_ne!(
            master.derive("a", Role::Uav(0)),
            master.derive("b", Role::Uav(0))
        );
        assert_ne!(
            master.derive("a", Role::Uav(0)),
            master.derive("a", Role::TargetSim)
        );
        assert_eq!(format!("{master:?}"), "Key(..)");
    }

    #[test]
    fn mission_names_are_checked() {
        assert!(check_mission_name("alpha_7-b").is_ok());
        for bad in ["", "a b", "a/b", "ü", &"x".repeat(MAX_NAME_LEN + 1)] {
            let e = check_mission_name(bad).unwrap_err().to_string();
            assert!(e.contains("mission name"), "{e}");
        }
    }

    #[test]
    fn a_key_folder_round_trips_and_is_not_overwritten() {
        let dir = std::env::temp_dir().join(format!("argus-auth-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_key_folder(&dir, "m1", 3).unwrap();
        let master = Key::read(&dir.join("world.key")).unwrap();
        let keys = MissionKeys::derive(&master, "m1", 3).unwrap();
        for role in [Role::Uav(0), Role::Uav(2), Role::TargetSim] {
            let k = Key::read(&dir.join(key_file(Some(role)))).unwrap();
            assert_eq!(Some(&k), keys.of(role));
        }
        assert!(keys.of(Role::Uav(3)).is_none());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.join("uav_1.key"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "readable by its owner only");
        }
        let again = write_key_folder(&dir, "m1", 3).unwrap_err().to_string();
        assert!(again.contains("world.key"), "{again}");
        std::fs::write(dir.join("bad.key"), "abc").unwrap();
        let e = Key::read(&dir.join("bad.key")).unwrap_err().to_string();
        assert!(e.contains("64 hexadecimal digits"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_key_file_names_its_cause_once_in_the_printed_chain() {
        let e = Key::read(Path::new("/nonexistent/argus/uav_0.key")).unwrap_err();
        let KeyError::Io { reason, .. } = &e else {
            panic!("not an I/O error: {e:?}")
        };
        assert_eq!(reason.kind(), std::io::ErrorKind::NotFound);
        let cause = reason.to_string();
        // As a node prints it: the message, then each source's.
        let chain = format!("{:#}", anyhow::Error::new(e));
        assert!(
            chain.starts_with("key file /nonexistent/argus/uav_0.key: "),
            "{chain}"
        );
        assert_eq!(chain.matches(&cause).count(), 1, "{chain}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config {
            cases: 500,
            failure_persistence: None,
            ..Default::default()
        })]

        /// Key files: arbitrary contents never panic, and only 64 hex digits are a key.
        #[test]
        fn arbitrary_key_files_are_refused_unless_64_hex_digits(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200)) {
            let path = std::env::temp_dir().join(format!("argus-key-fuzz-{}", std::process::id()));
            std::fs::write(&path, &bytes).unwrap();
            let read = Key::read(&path);
            let text = String::from_utf8_lossy(&bytes);
            let t = text.trim();
            let is_key = t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit());
            proptest::prop_assert_eq!(read.is_ok(), is_key && std::str::from_utf8(&bytes).is_ok());
        }
    }
}
