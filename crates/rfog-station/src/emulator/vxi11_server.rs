//! A VXI-11 instrument server for an emulated instrument: a portmapper (GETPORT for the core
//! channel) and the core channel (create_link, device_write, device_read, device_readstb,
//! device_clear, destroy_link, ...), each on its own TCP listener, so that VISA clients reach the
//! emulator as `TCPIP::HOST::INSTR`. Real instruments run the portmapper on port 111; here its
//! address is configurable (pyvisa-py looks on 111, or takes the core port as `HOST,PORT`).
//!
//! The output queue is the instrument's, as IEEE 488.2 has it: a response waits for
//! device_read, and a new program message sent before it is read discards it with -410
//! (Query INTERRUPTED) in the error queue, so a driver that does not read its replies is seen.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use super::line_server::{FaultState, LineOutcome};
use super::{Faults, LineDevice};
use crate::transport::vxi11::{
    procedure as proc, read_record, write_record, Xdr, XdrReader, CORE_PROGRAM, CORE_VERSION,
    ERROR_INVALID_LINK, ERROR_IO_TIMEOUT, ERROR_NOT_SUPPORTED, FLAG_END, FLAG_TERMCHAR_SET,
    IPPROTO_TCP, PORTMAPPER_GETPORT, PORTMAPPER_PROGRAM, PORTMAPPER_VERSION, REASON_CHR,
    REASON_END, REASON_REQCNT,
};

/// Largest block the emulated device takes in one device_write.
const MAX_RECEIVE: u32 = 16 * 1024;

/// A running VXI-11 server; stops when dropped.
pub struct Vxi11Handle {
    /// Where the portmapper listens.
    pub portmapper: SocketAddr,
    /// Where the core channel listens.
    pub core: SocketAddr,
    received: Arc<Mutex<Vec<String>>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Vxi11Handle {
    /// Every command line received so far over VXI-11, in order.
    pub fn received(&self) -> Vec<String> {
        self.received.lock().expect("received-lines lock").clone()
    }
}

impl Drop for Vxi11Handle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Serves `device` over VXI-11: the portmapper on `portmapper`, the core channel on `core`.
pub fn serve_vxi11(
    portmapper: TcpListener,
    core: TcpListener,
    device: Arc<Mutex<dyn LineDevice>>,
    faults: Faults,
) -> std::io::Result<Vxi11Handle> {
    let stop = Arc::new(AtomicBool::new(false));
    let received = Arc::new(Mutex::new(Vec::new()));
    let core_address = core.local_addr()?;
    let portmapper_address = portmapper.local_addr()?;
    let core_port = u32::from(core_address.port());
    let mapper_thread = accept_loop(portmapper, stop.clone(), move |stream, _| {
        let _ = serve_portmapper(stream, core_port);
    })?;
    let mut state = FaultState::new(faults, received.clone());
    let core_thread = accept_loop(core, stop.clone(), move |stream, stop| {
        let _ = serve_core(stream, &device, &mut state, stop);
    })?;
    Ok(Vxi11Handle {
        portmapper: portmapper_address,
        core: core_address,
        received,
        stop,
        threads: vec![mapper_thread, core_thread],
    })
}

fn accept_loop(
    listener: TcpListener,
    stop: Arc<AtomicBool>,
    mut serve: impl FnMut(TcpStream, &AtomicBool) + Send + 'static,
) -> std::io::Result<JoinHandle<()>> {
    listener.set_nonblocking(true)?;
    Ok(std::thread::spawn(move || {
        while !stop.load(Ordering::SeqCst) {
            match listener.accept() {
                Ok((stream, _)) => {
                    if stream.set_nonblocking(false).is_ok()
                        && stream.set_nodelay(true).is_ok()
                        && stream
                            .set_read_timeout(Some(Duration::from_millis(100)))
                            .is_ok()
                    {
                        serve(stream, &stop);
                    }
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }))
}

/// A call's header: xid, program, version, procedure; the arguments follow.
struct Call<'a> {
    xid: u32,
    program: u32,
    version: u32,
    procedure: u32,
    args: XdrReader<'a>,
}

fn parse_call(record: &[u8]) -> std::io::Result<Call<'_>> {
    let mut r = XdrReader::new(record);
    let xid = r.u32()?;
    let _call = r.u32()?;
    let _rpc_version = r.u32()?;
    let program = r.u32()?;
    let version = r.u32()?;
    let procedure = r.u32()?;
    r.u32()?; // credential flavor
    r.opaque()?;
    r.u32()?; // verifier flavor
    r.opaque()?;
    Ok(Call {
        xid,
        program,
        version,
        procedure,
        args: r,
    })
}

/// An accepted reply with `accept_stat` (0 success, 1 program unavailable, 3 procedure
/// unavailable) and results.
fn reply(xid: u32, accept_stat: u32, results: &[u8]) -> Vec<u8> {
    let mut m = Xdr::default();
    m.u32(xid).u32(1).u32(0); // REPLY, MSG_ACCEPTED
    m.u32(0).u32(0); // AUTH_NONE verifier
    m.u32(accept_stat);
    m.0.extend_from_slice(results);
    m.0
}

/// Reads one record, waiting while the connection is quiet; `None` when the client hung up.
fn next_record(stream: &mut TcpStream, stop: Option<&AtomicBool>) -> Option<Vec<u8>> {
    loop {
        let mut first = [0u8; 1];
        match stream.peek(&mut first) {
            Ok(0) => return None,
            Ok(_) => break,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
                    return None;
                }
            }
            Err(_) => return None,
        }
    }
    // A record has started: read it whole, allowing the rest time to arrive.
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let record = read_record(stream).ok();
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    record
}

fn serve_portmapper(mut stream: TcpStream, core_port: u32) -> std::io::Result<()> {
    while let Some(record) = next_record(&mut stream, None) {
        let mut call = parse_call(&record)?;
        let out = if call.program != PORTMAPPER_PROGRAM || call.version != PORTMAPPER_VERSION {
            reply(call.xid, 1, &[])
        } else {
            match call.procedure {
                0 => reply(call.xid, 0, &[]),
                PORTMAPPER_GETPORT => {
                    let (program, version, protocol) =
                        (call.args.u32()?, call.args.u32()?, call.args.u32()?);
                    let port = if program == CORE_PROGRAM
                        && version == CORE_VERSION
                        && protocol == IPPROTO_TCP
                    {
                        core_port
                    } else {
                        0
                    };
                    let mut r = Xdr::default();
                    r.u32(port);
                    reply(call.xid, 0, &r.0)
                }
                _ => reply(call.xid, 3, &[]),
            }
        };
        write_record(&mut stream, &out)?;
    }
    Ok(())
}

/// One link's buffers.
#[derive(Default)]
struct LinkBuffers {
    input: Vec<u8>,
    output: Vec<u8>,
}

fn serve_core(
    mut stream: TcpStream,
    device: &Arc<Mutex<dyn LineDevice>>,
    state: &mut FaultState,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    state.connected();
    let mut links: Vec<(i32, LinkBuffers)> = Vec::new();
    let mut next_link = 1;
    while let Some(record) = next_record(&mut stream, Some(stop)) {
        let mut call = parse_call(&record)?;
        if call.program != CORE_PROGRAM || call.version != CORE_VERSION {
            write_record(&mut stream, &reply(call.xid, 1, &[]))?;
            continue;
        }
        let a = &mut call.args;
        let mut r = Xdr::default();
        match call.procedure {
            proc::CREATE_LINK => {
                let (_client, _lock, _lock_timeout) = (a.i32()?, a.u32()?, a.u32()?);
                let name = String::from_utf8_lossy(a.opaque()?).to_ascii_lowercase();
                if name == "inst0" {
                    links.push((next_link, LinkBuffers::default()));
                    r.i32(0).i32(next_link).u32(0).u32(MAX_RECEIVE);
                    next_link += 1;
                } else {
                    r.i32(3).i32(0).u32(0).u32(0); // device not accessible
                }
            }
            proc::DEVICE_WRITE => {
                let link = a.i32()?;
                let (_io_timeout, _lock_timeout, flags) = (a.u32()?, a.u32()?, a.u32()?);
                let data = a.opaque()?;
                match links.iter_mut().find(|(l, _)| *l == link) {
                    None => {
                        r.i32(ERROR_INVALID_LINK).u32(0);
                    }
                    Some((_, buffers)) => {
                        buffers.input.extend_from_slice(data);
                        if flags & FLAG_END != 0 {
                            let message = String::from_utf8_lossy(&buffers.input).into_owned();
                            buffers.input.clear();
                            if !buffers.output.is_empty() {
                                // The unread response is lost, as on a real instrument.
                                buffers.output.clear();
                                device
                                    .lock()
                                    .expect("emulated device lock")
                                    .query_interrupted();
                            }
                            match state.line(device, &message) {
                                LineOutcome::Disconnect => return Ok(()),
                                LineOutcome::Reply(Some(answer)) => {
                                    buffers.output.extend_from_slice(answer.as_bytes());
                                    buffers.output.push(b'\n');
                                }
                                LineOutcome::Reply(None) => {}
                            }
                        }
                        r.i32(0).u32(data.len() as u32);
                    }
                }
            }
            proc::DEVICE_READ => {
                let link = a.i32()?;
                let (request, io_timeout, _lock) = (a.u32()?, a.u32()?, a.u32()?);
                let (flags, term) = (a.u32()?, a.u32()?);
                match links.iter_mut().find(|(l, _)| *l == link) {
                    None => {
                        r.i32(ERROR_INVALID_LINK).u32(0).opaque(&[]);
                    }
                    Some((_, buffers)) if buffers.output.is_empty() => {
                        // Nothing to read: the instrument waits out the I/O timeout.
                        std::thread::sleep(Duration::from_millis(u64::from(io_timeout.min(1000))));
                        r.i32(ERROR_IO_TIMEOUT).u32(0).opaque(&[]);
                    }
                    Some((_, buffers)) => {
                        let mut n = buffers.output.len().min(request.max(1) as usize);
                        let mut reason = 0;
                        if flags & FLAG_TERMCHAR_SET != 0 {
                            if let Some(i) =
                                buffers.output[..n].iter().position(|&b| b == term as u8)
                            {
                                n = i + 1;
                                reason |= REASON_CHR;
                            }
                        }
                        let data: Vec<u8> = buffers.output.drain(..n).collect();
                        if buffers.output.is_empty() {
                            reason |= REASON_END;
                        } else if reason == 0 {
                            reason = REASON_REQCNT;
                        }
                        r.i32(0).u32(reason).opaque(&data);
                    }
                }
            }
            proc::DEVICE_READSTB => {
                let link = a.i32()?;
                match links.iter().find(|(l, _)| *l == link) {
                    None => {
                        r.i32(ERROR_INVALID_LINK).u32(0);
                    }
                    Some((_, buffers)) => {
                        let stb = device
                            .lock()
                            .expect("emulated device lock")
                            .status_byte(!buffers.output.is_empty());
                        r.i32(0).u32(u32::from(stb));
                    }
                }
            }
            proc::DEVICE_CLEAR => {
                let link = a.i32()?;
                if let Some((_, b)) = links.iter_mut().find(|(l, _)| *l == link) {
                    *b = LinkBuffers::default();
                }
                r.i32(0);
            }
            proc::DEVICE_TRIGGER
            | proc::DEVICE_REMOTE
            | proc::DEVICE_LOCAL
            | proc::DEVICE_LOCK
            | proc::DEVICE_UNLOCK => {
                r.i32(0);
            }
            proc::DESTROY_LINK => {
                let link = a.i32()?;
                links.retain(|(l, _)| *l != link);
                r.i32(0);
            }
            _ => {
                r.i32(ERROR_NOT_SUPPORTED);
            }
        }
        write_record(&mut stream, &reply(call.xid, 0, &r.0))?;
    }
    Ok(())
}
