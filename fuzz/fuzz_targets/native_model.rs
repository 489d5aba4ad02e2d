//! The native loader must reject any byte string with an error, never panic, and
//! whatever it accepts must re-encode to a file it accepts again, of the same kind.
//!
//! Each input is tried twice: as it is (the header and checksum checks), and with its
//! payload length and CRC-32 rewritten to match, so that mutations of the payload reach
//! the postcard decoder and the model validation instead of dying at the checksum.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tandem::model::{ModelFile, HEADER_LEN, TRAILER_LEN};

fn check(data: &[u8]) {
    if let Ok(file) = ModelFile::from_bytes(data, Path::new("fuzz.tndm")) {
        let again = ModelFile::from_bytes(&file.to_bytes(), Path::new("again.tndm"))
            .expect("own output loads");
        assert_eq!(again.kind(), file.kind());
        assert_eq!(again.meta, file.meta);
        // Not `again == file`: loading renormalises GMM weights (which need only sum to
        // 1 within 1e-6), so a reload may differ in the last bit.
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= HEADER_LEN + TRAILER_LEN {
        let mut fixed = data.to_vec();
        let payload = (data.len() - HEADER_LEN - TRAILER_LEN) as u64;
        fixed[7..15].copy_from_slice(&payload.to_le_bytes());
        let end = fixed.len() - TRAILER_LEN;
        let crc = crc32fast::hash(&fixed[..end]);
        fixed[end..].copy_from_slice(&crc.to_le_bytes());
        check(&fixed);
    }
});
