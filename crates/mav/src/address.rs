//! Connection strings as MAVLink users write them (MAVProxy, MAVSDK, QGroundControl).
//!
//! - `udpin:HOST:PORT`: bind HOST:PORT and wait for the vehicle to send to it; reply to the
//!   address its frames come from. This is how a companion reaches PX4 SITL
//!   (`udpin:0.0.0.0:14540`) and the simulated fleet (`udpin:127.0.0.1:P+i`).
//! - `udpout:HOST:PORT`: send to HOST:PORT from an ephemeral port (ArduPilot SITL's
//!   `--out` ports, mavlink-router endpoints).
//! - `tcpout:HOST:PORT`: connect to a TCP server (ArduPilot SITL's `tcp:5760`).
//! - `serial:DEVICE:BAUD`: a UART, e.g. `serial:/dev/ttyAMA0:921600`.
//!
//! `udp://` and `tcp://` URL forms of MAVSDK are accepted too. Hosts must be IP literals
//! for UDP (we never resolve names for a socket we bind), names are fine for `tcpout`.

use std::net::SocketAddr;
use thiserror::Error;

/// A parsed connection string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Listen on this address; reply to the vehicle's source address.
    UdpIn(SocketAddr),
    /// Send to this address.
    UdpOut(SocketAddr),
    /// Connect over TCP to `host:port`.
    TcpOut(String),
    /// Serial device and baud rate.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
}

/// Why a connection string was refused.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum AddressError {
    /// No known scheme.
    #[error(
        "connection string {0:?}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEVICE:BAUD"
    )]
    UnknownScheme(String),
    /// HOST:PORT did not parse.
    #[error("connection string {input:?}: {part:?} is not an IP:PORT socket address")]
    BadSocketAddr {
        /// The whole string.
        input: String,
        /// The part that failed.
        part: String,
    },
    /// TCP target without a port.
    #[error("connection string {0:?}: tcpout needs HOST:PORT")]
    BadTcp(String),
    /// Serial string without a device or with a bad baud rate.
    #[error(
        "connection string {0:?}: serial needs DEVICE:BAUD with a baud rate like 57600 or 921600"
    )]
    BadSerial(String),
}

impl Address {
    /// Parse a connection string.
    pub fn parse(input: &str) -> Result<Address, AddressError> {
        let s = input.trim();
        let (scheme, rest) = if let Some(rest) = s.strip_prefix("udp://") {
            // MAVSDK: udp://:14540 and udp://0.0.0.0:14540 both listen.
            let rest =
                if rest.starts_with(':') { format!("0.0.0.0{rest}") } else { rest.to_owned() };
            ("udpin", rest)
        } else if let Some(rest) = s.strip_prefix("tcp://") {
            ("tcpout", rest.to_owned())
        } else if let Some((scheme, rest)) = s.split_once(':') {
            (scheme, rest.to_owned())
        } else {
            return Err(AddressError::UnknownScheme(input.to_owned()));
        };
        let sock = |part: &str| -> Result<SocketAddr, AddressError> {
            part.parse().map_err(|_| AddressError::BadSocketAddr {
                input: input.to_owned(),
                part: part.to_owned(),
            })
        };
        match scheme {
            "udpin" | "udp" => Ok(Address::UdpIn(sock(&rest)?)),
            "udpout" => Ok(Address::UdpOut(sock(&rest)?)),
            "tcpout" | "tcp" => match rest.rsplit_once(':') {
                Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => {
                    Ok(Address::TcpOut(rest))
                }
                _ => Err(AddressError::BadTcp(input.to_owned())),
            },
            "serial" => match rest.rsplit_once(':') {
                Some((path, baud)) if !path.is_empty() => match baud.parse::<u32>() {
                    Ok(baud) if baud > 0 => Ok(Address::Serial { path: path.to_owned(), baud }),
                    _ => Err(AddressError::BadSerial(input.to_owned())),
                },
                _ => Err(AddressError::BadSerial(input.to_owned())),
            },
            _ => Err(AddressError::UnknownScheme(input.to_owned())),
        }
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_forms_users_write() {
        assert_eq!(
            Address::parse("udpin:0.0.0.0:14540"),
            Ok(Address::UdpIn("0.0.0.0:14540".parse().expect("literal")))
        );
        assert_eq!(
            Address::parse("udpout:127.0.0.1:14550"),
            Ok(Address::UdpOut("127.0.0.1:14550".parse().expect("literal")))
        );
        assert_eq!(
            Address::parse("tcpout:localhost:5760"),
            Ok(Address::TcpOut("localhost:5760".into()))
        );
        assert_eq!(
            Address::parse("serial:/dev/ttyACM0:921600"),
            Ok(Address::Serial { path: "/dev/ttyACM0".into(), baud: 921_600 })
        );
        assert_eq!(
            Address::parse("udp://:14540"),
            Ok(Address::UdpIn("0.0.0.0:14540".parse().expect("literal")))
        );
    }

    #[test]
    fn refuses_with_clear_errors() {
        assert!(matches!(Address::parse("14540"), Err(AddressError::UnknownScheme(_))));
        assert!(matches!(
            Address::parse("udpin:localhost:14540"),
            Err(AddressError::BadSocketAddr { .. })
        ));
        assert!(matches!(Address::parse("udpin:0.0.0.0"), Err(AddressError::BadSocketAddr { .. })));
        assert!(matches!(Address::parse("tcpout:host"), Err(AddressError::BadTcp(_))));
        assert!(matches!(
            Address::parse("serial:/dev/ttyS0:fast"),
            Err(AddressError::BadSerial(_))
        ));
        assert!(matches!(Address::parse("quic:1.2.3.4:5"), Err(AddressError::UnknownScheme(_))));
        let msg = Address::parse("udpin:nope").err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("IP:PORT"), "{msg}");
    }
}
