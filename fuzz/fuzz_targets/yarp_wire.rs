//! The tcp carrier framing: carrier header, sender name, message index and blocks, port commands,
//! acks, text lines, name-server registrations.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_yarp::wire;

fuzz_target!(|data: &[u8]| {
    if data.len() >= 8 {
        let mut h = [0u8; 8];
        h.copy_from_slice(&data[..8]);
        let _ = wire::identify(&h);
    }
    let _ = wire::read_name(&mut &data[..]);
    let _ = wire::read_ack(&mut &data[..]);
    let mut r = data;
    while let Ok(Some(body)) = wire::read_message(&mut r) {
        if let Ok((_, used)) = wire::Command::decode(&body) {
            let _ = socialteach_yarp::binary::decode(&body[used..]);
        }
    }
    let _ = wire::Command::decode(data);
    let mut br = std::io::BufReader::new(data);
    while let Ok(Some(line)) = wire::read_line(&mut br) {
        let _ = socialteach_yarp::parse_registration(&line);
    }
});
