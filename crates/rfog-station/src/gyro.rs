//! Gyro data: the `GyroSource` role, read from framed byte streams (serial, TCP, UDP).

use std::io::{ErrorKind, Read};
use std::net::{TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use crate::error::StationError;
use rfog_run::{GyroSample, LinkStats};

use crate::frame::{DecodedFrame, FrameDecoder, FrameSpec};

/// The role of the gyro in a test: a stream of samples.
pub trait GyroSource: Send {
    /// Where the data come from (for the run record).
    fn identity(&mut self) -> Result<String, StationError>;
    /// Nominal output sample rate, Hz.
    fn sample_rate_hz(&self) -> f64;
    /// Appends the next `n` samples to `out`.
    fn read(&mut self, out: &mut Vec<GyroSample>, n: usize) -> Result<(), StationError>;
    /// Appends every sample already received but not yet read (a streaming gyro keeps sending
    /// while instruments are set; those samples predate the new input).
    fn drain(&mut self, out: &mut Vec<GyroSample>) -> Result<(), StationError>;
    /// Link statistics (checksum errors, sequence gaps).
    fn link_stats(&self) -> LinkStats;
}

/// A byte stream that can wait for data (with a timeout) or not wait at all (to drain what
/// is already buffered).
pub trait TimedRead: Read + Send {
    /// `Some(timeout)`: reads wait up to `timeout`; `None`: reads return at once.
    fn set_wait(&mut self, wait: Option<Duration>) -> std::io::Result<()>;
}

impl TimedRead for TcpStream {
    fn set_wait(&mut self, wait: Option<Duration>) -> std::io::Result<()> {
        self.set_nonblocking(wait.is_none())?;
        self.set_read_timeout(wait)
    }
}

impl TimedRead for serialport::TTYPort {
    fn set_wait(&mut self, wait: Option<Duration>) -> std::io::Result<()> {
        serialport::SerialPort::set_timeout(self, wait.unwrap_or(Duration::ZERO))
            .map_err(|e| std::io::Error::other(e.to_string()))
    }
}

/// A UDP socket read as a byte stream (each datagram holds whole frames).
#[derive(Debug)]
pub struct UdpStream(pub UdpSocket);

impl Read for UdpStream {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.recv(buf)
    }
}

impl TimedRead for UdpStream {
    fn set_wait(&mut self, wait: Option<Duration>) -> std::io::Result<()> {
        self.0.set_nonblocking(wait.is_none())?;
        self.0.set_read_timeout(wait)
    }
}

/// A gyro whose frames arrive on a byte stream with a read timeout.
pub struct FramedGyro<R: TimedRead> {
    address: String,
    stream: R,
    decoder: FrameDecoder,
    sample_rate_hz: f64,
    timeout: Duration,
    poll: Duration,
    /// The last sample's counter, extended to 64 bits.
    counter: Option<u64>,
    buffer: Vec<u8>,
}

impl<R: TimedRead> FramedGyro<R> {
    /// Reads frames of `spec` from `stream`, polling every `poll` and giving up after
    /// `timeout` without a frame.
    pub fn new(
        address: &str,
        mut stream: R,
        spec: FrameSpec,
        sample_rate_hz: f64,
        poll: Duration,
        timeout: Duration,
    ) -> Result<Self, StationError> {
        stream
            .set_wait(Some(poll))
            .map_err(|source| StationError::Connect {
                address: address.to_owned(),
                source,
            })?;
        Ok(Self {
            poll,
            address: address.to_owned(),
            stream,
            decoder: FrameDecoder::new(spec)?,
            sample_rate_hz,
            timeout,
            counter: None,
            buffer: vec![0; 8192],
        })
    }
}

impl<R: TimedRead> FramedGyro<R> {
    /// The sample of a decoded frame. The gyro's counter (often 8 or 16 bits) is extended to a
    /// 64-bit count that never wraps: the previous count plus one plus the samples the frame's
    /// counter says are missing. Without a counter field, samples are counted as they come.
    fn sample(&mut self, frame: &DecodedFrame) -> GyroSample {
        let counter = match self.counter {
            None => frame.counter.unwrap_or(0),
            Some(last) => last + 1 + frame.missing_before,
        };
        self.counter = Some(counter);
        GyroSample {
            counter,
            output: frame.output,
        }
    }
}

impl<R: TimedRead> GyroSource for FramedGyro<R> {
    fn identity(&mut self) -> Result<String, StationError> {
        Ok(format!("framed gyro at {}", self.address))
    }

    fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    fn read(&mut self, out: &mut Vec<GyroSample>, n: usize) -> Result<(), StationError> {
        let mut got = 0;
        let mut last_frame = Instant::now();
        while got < n {
            if let Some(frame) = self.decoder.next_frame() {
                out.push(self.sample(&frame));
                got += 1;
                last_frame = Instant::now();
                continue;
            }
            let timed_out = || StationError::Timeout {
                address: self.address.clone(),
                command: "gyro frame".into(),
                timeout: self.timeout,
            };
            match self.stream.read(&mut self.buffer) {
                Ok(0) => {
                    return Err(StationError::Disconnected {
                        address: self.address.clone(),
                        command: "gyro frame".into(),
                    })
                }
                Ok(k) => self.decoder.push(&self.buffer[..k]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if last_frame.elapsed() >= self.timeout {
                        return Err(timed_out());
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(StationError::Io {
                        address: self.address.clone(),
                        command: "gyro frame".into(),
                        source,
                    })
                }
            }
            if last_frame.elapsed() >= self.timeout {
                return Err(timed_out());
            }
        }
        Ok(())
    }

    fn drain(&mut self, out: &mut Vec<GyroSample>) -> Result<(), StationError> {
        let io_err = |source| StationError::Io {
            address: self.address.clone(),
            command: "drain gyro frames".into(),
            source,
        };
        self.stream.set_wait(None).map_err(io_err)?;
        // Until nothing is waiting; bounded in time, so a stream that arrives faster than it
        // is read cannot hold us here.
        let started = Instant::now();
        let result = loop {
            match self.stream.read(&mut self.buffer) {
                Ok(0) => break Ok(()),
                Ok(k) => {
                    self.decoder.push(&self.buffer[..k]);
                    if started.elapsed() > self.timeout {
                        break Ok(());
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    break Ok(())
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => break Err(e),
            }
        };
        let restored = self.stream.set_wait(Some(self.poll));
        result.and(restored).map_err(|e| StationError::Io {
            address: self.address.clone(),
            command: "drain gyro frames".into(),
            source: e,
        })?;
        while let Some(frame) = self.decoder.next_frame() {
            out.push(self.sample(&frame));
        }
        Ok(())
    }

    fn link_stats(&self) -> LinkStats {
        self.decoder.stats()
    }
}
