//! Line-oriented TCP transport for SCPI instruments and rate tables (raw socket, `\n`-terminated).

use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use crate::error::StationError;

/// A connection to an instrument that speaks in lines.
#[derive(Debug)]
pub struct LineClient {
    address: String,
    reader: BufReader<TcpStream>,
    writer: TcpStream,
    timeout: Duration,
}

impl LineClient {
    /// Connects to `host:port` with a timeout for connecting and for every answer.
    pub fn connect(address: &str, timeout: Duration) -> Result<Self, StationError> {
        let connect_err = |source| StationError::Connect {
            address: address.to_owned(),
            source,
        };
        let addr = address
            .to_socket_addrs()
            .map_err(connect_err)?
            .next()
            .ok_or_else(|| connect_err(std::io::Error::new(ErrorKind::NotFound, "no address")))?;
        let stream = TcpStream::connect_timeout(&addr, timeout).map_err(connect_err)?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(connect_err)?;
        stream
            .set_write_timeout(Some(timeout))
            .map_err(connect_err)?;
        stream.set_nodelay(true).map_err(connect_err)?;
        let writer = stream.try_clone().map_err(connect_err)?;
        Ok(Self {
            address: address.to_owned(),
            reader: BufReader::new(stream),
            writer,
            timeout,
        })
    }

    /// Drops the connection and connects again (after a disconnect or a stall).
    pub fn reconnect(&mut self) -> Result<(), StationError> {
        *self = Self::connect(&self.address.clone(), self.timeout)?;
        Ok(())
    }

    /// The address connected to.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// Sends one command line.
    pub fn send(&mut self, command: &str) -> Result<(), StationError> {
        let mut line = String::with_capacity(command.len() + 1);
        line.push_str(command);
        line.push('\n');
        self.writer
            .write_all(line.as_bytes())
            .map_err(|e| self.io_error(command, e))
    }

    /// Sends a query and returns its answer line, without the terminator.
    pub fn query(&mut self, command: &str) -> Result<String, StationError> {
        self.send(command)?;
        let mut answer = String::new();
        match self.reader.read_line(&mut answer) {
            Ok(0) => Err(StationError::Disconnected {
                address: self.address.clone(),
                command: command.to_owned(),
            }),
            Ok(_) => Ok(answer.trim_end_matches(['\r', '\n']).to_owned()),
            Err(e) => Err(self.io_error(command, e)),
        }
    }

    fn io_error(&self, command: &str, e: std::io::Error) -> StationError {
        match e.kind() {
            ErrorKind::WouldBlock | ErrorKind::TimedOut => StationError::Timeout {
                address: self.address.clone(),
                command: command.to_owned(),
                timeout: self.timeout,
            },
            ErrorKind::BrokenPipe | ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted => {
                StationError::Disconnected {
                    address: self.address.clone(),
                    command: command.to_owned(),
                }
            }
            _ => StationError::Io {
                address: self.address.clone(),
                command: command.to_owned(),
                source: e,
            },
        }
    }
}
