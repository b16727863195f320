//! Byte transports under the link: UDP (in/out), TCP client, serial. Only moves bytes.

use crate::address::Address;
use crate::codec::Framing;
use std::io;
use std::net::SocketAddr;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};

/// An open transport.
#[derive(Debug)]
pub enum Transport {
    /// UDP. `peer`: where frames go (fixed for udpout; learnt from the vehicle for udpin).
    Udp {
        /// The bound socket.
        socket: UdpSocket,
        /// Destination, if known.
        peer: Option<SocketAddr>,
        /// Whether `peer` is learnt from incoming frames (udpin).
        learn_peer: bool,
    },
    /// TCP client stream.
    Tcp(TcpStream),
    /// Serial port.
    Serial(tokio_serial::SerialStream),
}

impl Transport {
    /// Open the transport for an address.
    pub async fn open(address: &Address) -> io::Result<Transport> {
        match address {
            Address::UdpIn(bind) => {
                let socket = UdpSocket::bind(bind).await?;
                Ok(Transport::Udp { socket, peer: None, learn_peer: true })
            }
            Address::UdpOut(target) => {
                // Bind on the same side as the target: loopback stays loopback.
                let bind: SocketAddr = if target.ip().is_loopback() {
                    if target.is_ipv4() { "127.0.0.1:0" } else { "[::1]:0" }
                } else if target.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                }
                .parse()
                .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, format!("{e}")))?;
                let socket = UdpSocket::bind(bind).await?;
                Ok(Transport::Udp { socket, peer: Some(*target), learn_peer: false })
            }
            Address::TcpOut(target) => {
                Ok(Transport::Tcp(TcpStream::connect(target.as_str()).await?))
            }
            Address::Serial { path, baud } => {
                use tokio_serial::SerialPortBuilderExt;
                let port = tokio_serial::new(path.as_str(), *baud)
                    .open_native_async()
                    .map_err(|e| io::Error::other(format!("serial {path}: {e}")))?;
                Ok(Transport::Serial(port))
            }
        }
    }

    /// How bytes arrive on this transport.
    pub fn framing(&self) -> Framing {
        match self {
            Transport::Udp { .. } => Framing::Datagram,
            Transport::Tcp(_) | Transport::Serial(_) => Framing::Stream,
        }
    }

    /// Local address (UDP/TCP), for logs and tests.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match self {
            Transport::Udp { socket, .. } => socket.local_addr().ok(),
            Transport::Tcp(s) => s.local_addr().ok(),
            Transport::Serial(_) => None,
        }
    }

    /// Receive some bytes. Returns the count and, for UDP, the sender. `Ok((0, None))` on
    /// a stream means the other end closed.
    pub async fn recv(&mut self, buf: &mut [u8]) -> io::Result<(usize, Option<SocketAddr>)> {
        match self {
            Transport::Udp { socket, .. } => {
                let (n, from) = socket.recv_from(buf).await?;
                Ok((n, Some(from)))
            }
            Transport::Tcp(s) => Ok((s.read(buf).await?, None)),
            Transport::Serial(s) => Ok((s.read(buf).await?, None)),
        }
    }

    /// Learn the UDP reply address (udpin) from a datagram that carried our vehicle's frames.
    pub fn learn_peer(&mut self, from: SocketAddr) {
        if let Transport::Udp { peer, learn_peer: true, .. } = self
            && *peer != Some(from)
        {
            tracing::info!(%from, "vehicle address learnt");
            *peer = Some(from);
        }
    }

    /// Send one encoded frame. `Ok(false)`: no destination known yet (udpin before the
    /// vehicle spoke), nothing sent.
    pub async fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        match self {
            Transport::Udp { socket, peer, .. } => match peer {
                Some(p) => socket.send_to(bytes, *p).await.map(|_| true),
                None => Ok(false),
            },
            Transport::Tcp(s) => s.write_all(bytes).await.map(|_| true),
            Transport::Serial(s) => s.write_all(bytes).await.map(|_| true),
        }
    }
}
