//! Contract: a checkpoint's bytes depend only on the network (architecture and parameters), so
//! that "identical checkpoint bytes" can be tested across runs and thread counts. (The
//! safetensors writer takes its metadata as a `HashMap`, whose order changes from map to map;
//! the header is written with sorted keys.)

use rearrange::nn::{Arch, QNet, load, save};

#[test]
fn the_same_network_always_gives_the_same_bytes() {
    let dir = std::env::temp_dir().join(format!("rearrange-ckpt-bytes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let net = QNet::new(&Arch::default(), 5).unwrap();
    let mut first: Option<Vec<u8>> = None;
    // Two metadata keys: each save has a 1/2 chance of the other order if unsorted, so 16
    // saves miss a regression with probability 2^-15.
    for i in 0..16 {
        let path = dir.join(format!("p{i}.safetensors"));
        save(&path, net.arch(), net.params()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap());
        assert_eq!(header_len % 8, 0, "header padded to 8 bytes");
        match &first {
            None => first = Some(bytes),
            Some(f) => assert!(f == &bytes, "save {i} wrote other bytes"),
        }
        let (arch, params) = load(&path).unwrap();
        assert_eq!(&arch, net.arch());
        assert!(
            params
                .iter()
                .zip(net.params())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
