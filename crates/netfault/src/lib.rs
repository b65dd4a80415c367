//! Network faults for one process, from userspace: an `LD_PRELOAD` library that wraps the
//! process's UDP sends (`sendto`, `sendmsg`) and, seeded, drops, duplicates, delays and
//! reorders datagrams. This kernel has no netem, so the fault-injection harness
//! (`launch_scripts/fault.sh`, the system tests) puts this under one node's DDS.
//!
//! Set in the node's environment:
//! `LD_PRELOAD=.../libargus_netfault.so ARGUS_NETFAULT="loss=0.1,dup=0,delay_ms=20,jitter_ms=10,reorder=0.25,seed=7"`.
//! Every key is optional (default 0; seed 0; no gate). With `gate=PATH`, faults apply only
//! while the file PATH exists (checked per datagram), so that a harness can start them once a
//! mission runs. `loss`, `dup` and `reorder` are probabilities
//! per datagram; a delayed datagram leaves after `delay_ms` plus a uniform draw of
//! `jitter_ms`; a reordered one waits a further `delay_ms + jitter_ms + 1` ms so that later
//! datagrams overtake it. Only datagram sockets are touched; TCP and Unix streams pass.
//! A malformed `ARGUS_NETFAULT` is reported on stderr once and no fault is injected.
//! Counters go to stderr at exit when `ARGUS_NETFAULT_REPORT=1`.

use libc::{c_int, c_void, msghdr, size_t, sockaddr, socklen_t, ssize_t};
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

pub mod plan;

pub use plan::{FaultPlan, PlanError};

type SendtoFn = unsafe extern "C" fn(
    c_int,
    *const c_void,
    size_t,
    c_int,
    *const sockaddr,
    socklen_t,
) -> ssize_t;
type SendmsgFn = unsafe extern "C" fn(c_int, *const msghdr, c_int) -> ssize_t;

/// What happens to one datagram.
enum Fate {
    Pass,
    Drop,
    Duplicate,
    Delay(Duration),
}

struct Shim {
    plan: FaultPlan,
    rng: Mutex<ChaCha8Rng>,
    real_sendto: SendtoFn,
    real_sendmsg: SendmsgFn,
    delayed: Mutex<BinaryHeap<Delayed>>,
    wake: Condvar,
    dropped: AtomicU64,
    duplicated: AtomicU64,
    delayed_count: AtomicU64,
    passed: AtomicU64,
}

/// A datagram held back, to be sent at `due` (earliest first in the heap).
struct Delayed {
    due: Instant,
    seq: u64,
    fd: c_int,
    data: Vec<u8>,
    addr: Vec<u8>,
}

impl PartialEq for Delayed {
    fn eq(&self, o: &Self) -> bool {
        (self.due, self.seq) == (o.due, o.seq)
    }
}
impl Eq for Delayed {}
impl PartialOrd for Delayed {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Delayed {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.due, o.seq).cmp(&(self.due, self.seq))
    }
}

static SHIM: OnceLock<Option<Shim>> = OnceLock::new();
static SEQ: AtomicU64 = AtomicU64::new(0);

fn real<T>(name: &std::ffi::CStr) -> T {
    // SAFETY: RTLD_NEXT finds the C library's symbol of this name, whose type is `T`.
    unsafe {
        let p = libc::dlsym(libc::RTLD_NEXT, name.as_ptr());
        assert!(!p.is_null(), "netfault: no {name:?} after this library");
        std::mem::transmute_copy(&p)
    }
}

fn shim() -> Option<&'static Shim> {
    SHIM.get_or_init(|| {
        let spec = std::env::var("ARGUS_NETFAULT").unwrap_or_default();
        let plan = match FaultPlan::parse(&spec) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("netfault: ARGUS_NETFAULT ignored: {e}");
                return None;
            }
        };
        let shim = Shim {
            rng: Mutex::new(ChaCha8Rng::seed_from_u64(plan.seed)),
            plan,
            real_sendto: real(c"sendto"),
            real_sendmsg: real(c"sendmsg"),
            delayed: Mutex::new(BinaryHeap::new()),
            wake: Condvar::new(),
            dropped: AtomicU64::new(0),
            duplicated: AtomicU64::new(0),
            delayed_count: AtomicU64::new(0),
            passed: AtomicU64::new(0),
        };
        if std::env::var("ARGUS_NETFAULT_REPORT").as_deref() == Ok("1") {
            // SAFETY: registering a plain extern "C" function with atexit.
            unsafe { libc::atexit(report_at_exit) };
        }
        Some(shim)
    })
    .as_ref()
}

extern "C" fn report_at_exit() {
    if let Some(s) = SHIM.get().and_then(Option::as_ref) {
        eprintln!(
            "netfault: {} passed, {} dropped, {} duplicated, {} delayed",
            s.passed.load(Ordering::Relaxed),
            s.dropped.load(Ordering::Relaxed),
            s.duplicated.load(Ordering::Relaxed),
            s.delayed_count.load(Ordering::Relaxed)
        );
    }
}

fn is_datagram(fd: c_int) -> bool {
    let mut kind: c_int = 0;
    let mut len = std::mem::size_of::<c_int>() as socklen_t;
    // SAFETY: SO_TYPE writes one c_int into `kind`.
    let r = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_TYPE,
            (&mut kind as *mut c_int).cast(),
            &mut len,
        )
    };
    r == 0 && kind == libc::SOCK_DGRAM
}

impl Shim {
    fn fate(&self) -> Fate {
        let p = &self.plan;
        if p.gate.as_deref().is_some_and(|g| !g.exists()) {
            return Fate::Pass;
        }
        let mut rng = self.rng.lock().unwrap_or_else(|e| e.into_inner());
        if p.loss > 0.0 && rng.random::<f64>() < p.loss {
            return Fate::Drop;
        }
        if p.dup > 0.0 && rng.random::<f64>() < p.dup {
            return Fate::Duplicate;
        }
        let mut ms = 0.0;
        if p.delay_ms > 0.0 || p.jitter_ms > 0.0 {
            ms = p.delay_ms + p.jitter_ms * rng.random::<f64>();
        }
        if p.reorder > 0.0 && rng.random::<f64>() < p.reorder {
            ms += p.delay_ms + p.jitter_ms + 1.0;
        }
        if ms > 0.0 {
            Fate::Delay(Duration::from_secs_f64(ms / 1000.0))
        } else {
            Fate::Pass
        }
    }

    fn hold(&'static self, fd: c_int, data: Vec<u8>, addr: Vec<u8>, after: Duration) {
        static SENDER: OnceLock<()> = OnceLock::new();
        SENDER.get_or_init(|| {
            std::thread::Builder::new()
                .name("netfault delay".into())
                .spawn(move || self.send_delayed())
                .expect("netfault: cannot start its delay thread");
        });
        let mut q = self.delayed.lock().unwrap_or_else(|e| e.into_inner());
        q.push(Delayed {
            due: Instant::now() + after,
            seq: SEQ.fetch_add(1, Ordering::Relaxed),
            fd,
            data,
            addr,
        });
        self.wake.notify_one();
    }

    fn send_delayed(&self) {
        let mut q = self.delayed.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            let now = Instant::now();
            match q.peek() {
                None => q = self.wake.wait(q).unwrap_or_else(|e| e.into_inner()),
                Some(d) if d.due > now => {
                    let wait = d.due - now;
                    q = self
                        .wake
                        .wait_timeout(q, wait)
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
                Some(_) => {
                    let d = q.pop().expect("peeked");
                    let (addr, alen) = if d.addr.is_empty() {
                        (std::ptr::null(), 0)
                    } else {
                        (
                            d.addr.as_ptr().cast::<sockaddr>(),
                            d.addr.len() as socklen_t,
                        )
                    };
                    // SAFETY: the buffers are owned here; the fd may have closed meanwhile, in
                    // which case the call fails harmlessly (as a late datagram would be lost).
                    unsafe {
                        (self.real_sendto)(
                            d.fd,
                            d.data.as_ptr().cast(),
                            d.data.len(),
                            0,
                            addr,
                            alen,
                        )
                    };
                }
            }
        }
    }
}

/// Wraps `sendto(2)`: faults for datagram sockets when `ARGUS_NETFAULT` asks for them.
///
/// # Safety
/// The caller's contract is `sendto(2)`'s.
#[no_mangle]
pub unsafe extern "C" fn sendto(
    fd: c_int,
    buf: *const c_void,
    len: size_t,
    flags: c_int,
    addr: *const sockaddr,
    alen: socklen_t,
) -> ssize_t {
    let Some(s) = shim() else {
        let f: SendtoFn = real(c"sendto");
        return f(fd, buf, len, flags, addr, alen);
    };
    if !is_datagram(fd) {
        return (s.real_sendto)(fd, buf, len, flags, addr, alen);
    }
    match s.fate() {
        Fate::Pass => {
            s.passed.fetch_add(1, Ordering::Relaxed);
            (s.real_sendto)(fd, buf, len, flags, addr, alen)
        }
        Fate::Drop => {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            len as ssize_t
        }
        Fate::Duplicate => {
            s.duplicated.fetch_add(1, Ordering::Relaxed);
            (s.real_sendto)(fd, buf, len, flags, addr, alen);
            (s.real_sendto)(fd, buf, len, flags, addr, alen)
        }
        Fate::Delay(d) => {
            s.delayed_count.fetch_add(1, Ordering::Relaxed);
            let data = std::slice::from_raw_parts(buf.cast::<u8>(), len).to_vec();
            let addr = if addr.is_null() {
                Vec::new()
            } else {
                std::slice::from_raw_parts(addr.cast::<u8>(), alen as usize).to_vec()
            };
            s.hold(fd, data, addr, d);
            len as ssize_t
        }
    }
}

/// Wraps `sendmsg(2)`: a datagram that is dropped reports success; delayed and reordered
/// datagrams are gathered from their iovecs and sent later with `sendto`.
///
/// # Safety
/// The caller's contract is `sendmsg(2)`'s.
#[no_mangle]
pub unsafe extern "C" fn sendmsg(fd: c_int, msg: *const msghdr, flags: c_int) -> ssize_t {
    let Some(s) = shim() else {
        let f: SendmsgFn = real(c"sendmsg");
        return f(fd, msg, flags);
    };
    if msg.is_null() || !is_datagram(fd) {
        return (s.real_sendmsg)(fd, msg, flags);
    }
    let m = &*msg;
    let iov = std::slice::from_raw_parts(m.msg_iov, m.msg_iovlen);
    let total: usize = iov.iter().map(|v| v.iov_len).sum();
    match s.fate() {
        Fate::Pass => {
            s.passed.fetch_add(1, Ordering::Relaxed);
            (s.real_sendmsg)(fd, msg, flags)
        }
        Fate::Drop => {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            total as ssize_t
        }
        Fate::Duplicate => {
            s.duplicated.fetch_add(1, Ordering::Relaxed);
            (s.real_sendmsg)(fd, msg, flags);
            (s.real_sendmsg)(fd, msg, flags)
        }
        Fate::Delay(d) => {
            s.delayed_count.fetch_add(1, Ordering::Relaxed);
            let mut data = Vec::with_capacity(total);
            for v in iov {
                data.extend_from_slice(std::slice::from_raw_parts(
                    v.iov_base.cast::<u8>(),
                    v.iov_len,
                ));
            }
            let addr = if m.msg_name.is_null() {
                Vec::new()
            } else {
                std::slice::from_raw_parts(m.msg_name.cast::<u8>(), m.msg_namelen as usize).to_vec()
            };
            s.hold(fd, data, addr, d);
            total as ssize_t
        }
    }
}
