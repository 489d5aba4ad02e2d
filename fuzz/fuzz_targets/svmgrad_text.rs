//! The SVMGrad model and test-data readers on arbitrary text: errors, never panics; an
//! accepted model writes back to text that reads as the same model.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tandem::model::{format_svmgrad, parse_svmgrad, parse_svmgrad_test_data};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.txt");
    if let Ok(b) = parse_svmgrad(text, path, None) {
        let again = parse_svmgrad(&format_svmgrad(&b), path, None).expect("own output reads");
        assert_eq!(again, b);
    }
    let _ = parse_svmgrad_test_data(text, path);
});
