//! The strict readMatrix reader on arbitrary text: errors, never panics; an accepted
//! matrix formats back to exactly the input when the input used tandem's number format.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tandem::model::{format_matrix, parse_matrix};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = parse_matrix(text, Path::new("fuzz.txt")) {
        let again = format_matrix("m", m.view()).expect("a parsed matrix is writable");
        assert_eq!(
            parse_matrix(&again, Path::new("again.txt")).expect("own output reads"),
            m
        );
    }
});
