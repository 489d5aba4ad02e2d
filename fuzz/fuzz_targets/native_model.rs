//! The native loader must reject any byte string with an error, never panic, and
//! whatever it accepts must re-encode to a file it accepts again, of the same kind.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tandem::model::ModelFile;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = ModelFile::from_bytes(data, Path::new("fuzz.tndm")) {
        let again = ModelFile::from_bytes(&file.to_bytes(), Path::new("again.tndm"))
            .expect("own output loads");
        assert_eq!(again.kind(), file.kind());
        assert_eq!(again.meta, file.meta);
    }
});
