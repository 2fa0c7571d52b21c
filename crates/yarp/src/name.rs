//! The name-server client (`yarpserver`, `/root`): the text `NAME_SERVER` protocol, one TCP
//! connection per command (`shared/yarp/PROTOCOL.md` §2a). The server's address comes from
//! `yarp.conf` (`$YARP_CONFIG_HOME/yarp.conf`, else `$XDG_CONFIG_HOME/yarp/yarp.conf`, else
//! `~/.config/yarp/yarp.conf`, one line `IP PORT yarp`) or is given; this client never multicasts.

use crate::error::{Error, Result};
use std::io::{BufReader, Write};
use std::net::{IpAddr, SocketAddr, TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long a name-server command may take.
pub const NAME_TIMEOUT: Duration = Duration::from_secs(2);

/// Where a port listens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Contact {
    /// The port's name.
    pub name: String,
    /// Its host (an IP address).
    pub host: String,
    /// Its TCP port.
    pub port: u16,
    /// The carrier it accepts (`tcp`).
    pub carrier: String,
}

impl Contact {
    /// The socket address of the host and port.
    pub fn addr(&self) -> Result<SocketAddr> {
        (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map_err(Error::io(&format!("resolving {}:{}", self.host, self.port)))?
            .next()
            .ok_or_else(|| Error::NameServer(format!("{} has no address", self.host)))
    }
}

/// A name server at a known address, and the address this process's ports register with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NameServer {
    /// Its socket address.
    pub addr: SocketAddr,
    /// The address ports listen on and register; `None`: chosen by [`NameServer::local_host`].
    pub host: Option<IpAddr>,
}

/// The environment variable that names the address to register, as YARP's own `YARP_IP`.
pub const YARP_IP: &str = "YARP_IP";

/// The address ports register for a name server at `ns` (see [`NameServer::local_host`]):
/// `given`, else `env` (the value of `YARP_IP`), else loopback for a name server on loopback,
/// else `route(ns)`, the local address of the interface that routes to it.
pub fn choose_host(
    ns: SocketAddr,
    given: Option<IpAddr>,
    env: Option<&str>,
    route: impl FnOnce(SocketAddr) -> std::io::Result<IpAddr>,
) -> Result<IpAddr> {
    if let Some(ip) = given {
        return Ok(ip);
    }
    if let Some(v) = env.map(str::trim).filter(|v| !v.is_empty()) {
        return v
            .parse()
            .map_err(|_| Error::NameServer(format!("{YARP_IP}={v:?} is not an IP address")));
    }
    if ns.ip().is_loopback() {
        return Ok(ns.ip());
    }
    let ip = route(ns).map_err(Error::io(&format!(
        "finding the interface that routes to the name server {ns} (set {YARP_IP} or --host)"
    )))?;
    if ip.is_unspecified() {
        return Err(Error::NameServer(format!(
            "no interface routes to the name server {ns}; set {YARP_IP} or --host"
        )));
    }
    Ok(ip)
}

/// The local address of the interface the kernel would use to reach `to` (a UDP socket is
/// connected, which sends nothing).
pub fn route_to(to: SocketAddr) -> std::io::Result<IpAddr> {
    let any: SocketAddr = if to.is_ipv4() {
        (std::net::Ipv4Addr::UNSPECIFIED, 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let s = std::net::UdpSocket::bind(any)?;
    s.connect(to)?;
    Ok(s.local_addr()?.ip())
}

/// The conf file YARP 3.5 reads for the name server's address.
pub fn conf_path() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("YARP_CONFIG_HOME") {
        return Some(Path::new(&d).join("yarp.conf"));
    }
    if let Some(d) = std::env::var_os("XDG_CONFIG_HOME") {
        return Some(Path::new(&d).join("yarp").join("yarp.conf"));
    }
    std::env::var_os("HOME").map(|h| Path::new(&h).join(".config/yarp/yarp.conf"))
}

impl NameServer {
    /// The name server at `addr`.
    pub fn at(addr: SocketAddr) -> NameServer {
        NameServer { addr, host: None }
    }

    /// The same name server, with the ports registering `host` (`--host`; `None`: chosen).
    pub fn with_host(self, host: Option<IpAddr>) -> NameServer {
        NameServer { host, ..self }
    }

    /// The address this process's ports listen on and register, so that peers on other
    /// machines can reach them: the one given ([`NameServer::with_host`], `--host`), else
    /// `$YARP_IP`, else loopback when the name server is on loopback, else the address of the
    /// interface that routes to the name server (as YARP chooses when the name server is on
    /// another machine).
    pub fn local_host(&self) -> Result<IpAddr> {
        choose_host(
            self.addr,
            self.host,
            std::env::var(YARP_IP).ok().as_deref(),
            route_to,
        )
    }

    /// The name server named by `yarp.conf` (see the module documentation).
    pub fn from_conf() -> Result<NameServer> {
        let path = conf_path().ok_or_else(|| {
            Error::NameServer(
                "no YARP_CONFIG_HOME, XDG_CONFIG_HOME or HOME to find yarp.conf".into(),
            )
        })?;
        NameServer::from_conf_file(&path)
    }

    /// The name server named by the conf file at `path`.
    pub fn from_conf_file(path: &Path) -> Result<NameServer> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Error::NameServer(format!(
                "cannot read {} ({e}); start `yarpserver --write` or give the address",
                path.display()
            ))
        })?;
        let mut words = text.split_whitespace();
        let (Some(ip), Some(port)) = (words.next(), words.next()) else {
            return Err(Error::NameServer(format!(
                "{} should read `IP PORT yarp`, found {:?}",
                path.display(),
                text.trim()
            )));
        };
        let port: u16 = port.parse().map_err(|_| {
            Error::NameServer(format!("{}: port {port:?} is not a number", path.display()))
        })?;
        let addr = (ip, port)
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| {
                Error::NameServer(format!("{}: {ip}:{port} is not an address", path.display()))
            })?;
        Ok(NameServer::at(addr))
    }

    /// Sends one text command; returns the reply lines before `*** end of message`.
    pub fn command(&self, cmd: &str) -> Result<Vec<String>> {
        let what = format!("name server {} ({cmd})", self.addr);
        let mut s = TcpStream::connect_timeout(&self.addr, NAME_TIMEOUT)
            .map_err(|e| Error::NameServer(format!("cannot reach {what}: {e}")))?;
        s.set_read_timeout(Some(NAME_TIMEOUT))
            .and_then(|_| s.set_write_timeout(Some(NAME_TIMEOUT)))
            .map_err(Error::io(&what))?;
        s.write_all(format!("NAME_SERVER {cmd}\n").as_bytes())
            .map_err(Error::io(&what))?;
        let mut r = BufReader::new(s);
        let mut lines = Vec::new();
        loop {
            match crate::wire::read_line(&mut r)? {
                None => {
                    return Err(Error::NameServer(format!(
                        "{what}: connection closed before `*** end of message`"
                    )))
                }
                Some(l) if l.starts_with("***") => return Ok(lines),
                Some(l) => {
                    if lines.len() > 100_000 {
                        return Err(Error::NameServer(format!("{what}: reply too long")));
                    }
                    lines.push(l)
                }
            }
        }
    }

    /// Where `name` listens, or `None` when it is not registered.
    pub fn query(&self, name: &str) -> Result<Option<Contact>> {
        check_name(name)?;
        let lines = self.command(&format!("query {name}"))?;
        Ok(lines.iter().find_map(|l| parse_registration(l)))
    }

    /// Registers `name` at `host:port` (tcp).
    pub fn register(&self, name: &str, host: &str, port: u16) -> Result<Contact> {
        check_name(name)?;
        let lines = self.command(&format!("register {name} tcp {host} {port}"))?;
        let c = lines
            .iter()
            .find_map(|l| parse_registration(l))
            .ok_or_else(|| {
                Error::NameServer(format!("register {name} got no registration: {lines:?}"))
            })?;
        if c.port != port {
            return Err(Error::NameServer(format!(
                "register {name} at port {port} was given port {} instead",
                c.port
            )));
        }
        Ok(c)
    }

    /// Removes the registration of `name`.
    pub fn unregister(&self, name: &str) -> Result<()> {
        check_name(name)?;
        self.command(&format!("unregister {name}")).map(|_| ())
    }

    /// Every registration the server holds.
    pub fn list(&self) -> Result<Vec<Contact>> {
        let lines = self.command("list")?;
        Ok(lines.iter().filter_map(|l| parse_registration(l)).collect())
    }
}

/// A port name: starts with '/', printable, no spaces.
pub fn check_name(name: &str) -> Result<()> {
    if name.starts_with('/')
        && name.len() > 1
        && name.len() <= crate::wire::MAX_NAME
        && name.bytes().all(|b| b.is_ascii_graphic() && b != b'"')
    {
        Ok(())
    } else {
        Err(Error::NameServer(format!(
            "port name {name:?} must start with '/' and hold no spaces or quotes"
        )))
    }
}

/// `registration name /r ip 127.0.0.1 port 10002 type tcp`.
pub fn parse_registration(line: &str) -> Option<Contact> {
    let w: Vec<&str> = line.split_whitespace().collect();
    if w.first() != Some(&"registration") {
        return None;
    }
    let field = |key: &str| w.windows(2).find(|p| p[0] == key).map(|p| p[1]);
    Some(Contact {
        name: field("name")?.to_string(),
        host: field("ip")?.to_string(),
        port: field("port")?.parse().ok()?,
        carrier: field("type").unwrap_or("tcp").to_string(),
    })
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;

    #[test]
    fn the_registered_host_is_given_then_yarp_ip_then_the_route() {
        let remote: SocketAddr = "10.77.0.1:10000".parse().unwrap();
        let given: IpAddr = "10.77.0.9".parse().unwrap();
        let routed: IpAddr = "10.77.0.2".parse().unwrap();
        let no_route = |_: SocketAddr| -> std::io::Result<IpAddr> { panic!("route asked for") };
        assert_eq!(
            choose_host(remote, Some(given), Some("10.77.0.3"), no_route).unwrap(),
            given
        );
        assert_eq!(
            choose_host(remote, None, Some(" 10.77.0.3 "), no_route).unwrap(),
            "10.77.0.3".parse::<IpAddr>().unwrap()
        );
        let e = choose_host(remote, None, Some("eth0"), no_route).unwrap_err();
        assert!(
            e.to_string()
                .contains("YARP_IP=\"eth0\" is not an IP address"),
            "{e}"
        );
        // A name server on loopback: the ports stay on loopback, whatever the routes.
        let local: SocketAddr = "127.0.0.1:10000".parse().unwrap();
        assert_eq!(
            choose_host(local, None, None, no_route).unwrap(),
            "127.0.0.1".parse::<IpAddr>().unwrap()
        );
        assert_eq!(
            choose_host(remote, None, Some(""), |to| {
                assert_eq!(to, remote);
                Ok(routed)
            })
            .unwrap(),
            routed
        );
        let e = choose_host(remote, None, None, |_| {
            Err(std::io::Error::new(
                std::io::ErrorKind::NetworkUnreachable,
                "unreachable",
            ))
        })
        .unwrap_err();
        assert!(e.to_string().contains("set YARP_IP or --host"), "{e}");
    }

    #[test]
    fn the_route_to_loopback_is_loopback() {
        assert_eq!(
            route_to("127.0.0.1:10000".parse().unwrap()).unwrap(),
            "127.0.0.1".parse::<IpAddr>().unwrap()
        );
    }

    #[test]
    fn parses_registrations() {
        let c =
            parse_registration("registration name /r ip 127.0.0.1 port 10002 type tcp").unwrap();
        assert_eq!(
            c,
            Contact {
                name: "/r".into(),
                host: "127.0.0.1".into(),
                port: 10002,
                carrier: "tcp".into()
            }
        );
        assert!(parse_registration("*** end of message").is_none());
        assert!(parse_registration("registration name /r ip x port nope").is_none());
    }

    #[test]
    fn conf_files_are_checked() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("yarp.conf");
        std::fs::write(&p, "127.0.0.1 10000 yarp\n").unwrap();
        assert_eq!(
            NameServer::from_conf_file(&p).unwrap().addr,
            "127.0.0.1:10000".parse().unwrap()
        );
        std::fs::write(&p, "127.0.0.1\n").unwrap();
        assert!(NameServer::from_conf_file(&p)
            .unwrap_err()
            .to_string()
            .contains("IP PORT"));
        std::fs::write(&p, "127.0.0.1 huge yarp").unwrap();
        assert!(NameServer::from_conf_file(&p).is_err());
        let e = NameServer::from_conf_file(&d.path().join("none.conf")).unwrap_err();
        assert!(e.to_string().contains("yarpserver --write"), "{e}");
    }

    #[test]
    fn names_are_checked() {
        assert!(check_name("/socialteach/rgb:i").is_ok());
        assert!(check_name("rgb").is_err());
        assert!(check_name("/a b").is_err());
        assert!(check_name("/").is_err());
    }

    #[test]
    fn unreachable_server_is_named() {
        // A port nobody listens on (bound, then dropped).
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        drop(l);
        let e = NameServer::at(addr).query("/x").unwrap_err();
        assert!(e.to_string().contains("cannot reach"), "{e}");
    }
}
