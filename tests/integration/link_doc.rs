//! Keeps `docs/protocol.md` honest: its signal and parameter tables must be exactly the ones
//! generated from the code's const tables, and its CRC check value must be the code's.

use gimbal_bench::link::frame::CRC32;
use gimbal_bench::link::{params, signals};

fn doc() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/protocol.md")).unwrap()
}

#[test]
fn signal_table_matches_code() {
    assert!(doc().contains(&signals::catalogue_markdown()));
}

#[test]
fn param_table_matches_code() {
    assert!(doc().contains(&params::params_markdown()));
}

#[test]
fn crc_check_value_in_doc_is_the_code_s() {
    let check = format!("0x{:08X}", CRC32.checksum(b"123456789"));
    assert_eq!(check, "0xCBF43926");
    assert!(doc().contains(&check));
}
