//! Consistent Overhead Byte Stuffing (COBS): removes every 0x00 from a frame so that 0x00 can
//! delimit frames on the wire.
//!
//! Hand-written (about 40 lines) rather than taken from the `cobs` crate because the streaming
//! decoder wants one thing the crate does not give directly: decoding *in place* in the
//! decoder's fixed buffer, so a received frame is never copied or allocated.

/// Worst-case encoded length of `n` bytes (without the 0x00 delimiter): one code byte for the
/// first block plus one per further run of 254 non-zero bytes.
pub const fn max_encoded_len(n: usize) -> usize {
    n + 1 + n / 254
}

/// Encodes `src` into `dst` (at least `max_encoded_len(src.len())` bytes) and returns the
/// encoded length. The output contains no 0x00.
pub fn encode(src: &[u8], dst: &mut [u8]) -> usize {
    let mut code_at = 0;
    let mut out = 1;
    let mut code: u8 = 1;
    for &b in src {
        if b == 0 {
            dst[code_at] = code;
            code_at = out;
            out += 1;
            code = 1;
        } else {
            dst[out] = b;
            out += 1;
            code += 1;
            if code == 0xFF {
                dst[code_at] = code;
                code_at = out;
                out += 1;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    out
}

/// Decodes a COBS block (without its delimiter) in place; returns the decoded length, or
/// `None` when the block is not valid COBS (a 0x00 inside, or a code running past the end).
pub fn decode_in_place(buf: &mut [u8]) -> Option<usize> {
    let n = buf.len();
    let mut r = 0;
    let mut w = 0;
    while r < n {
        let code = buf[r] as usize;
        if code == 0 {
            return None;
        }
        r += 1;
        let end = r + code - 1;
        if end > n {
            return None;
        }
        // The write position never passes the read position, so copying forward is safe.
        buf.copy_within(r..end, w);
        w += code - 1;
        r = end;
        if code != 0xFF && r < n {
            buf[w] = 0;
            w += 1;
        }
    }
    Some(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(src: &[u8]) {
        let mut enc = vec![0u8; max_encoded_len(src.len())];
        let n = encode(src, &mut enc);
        assert!(n <= max_encoded_len(src.len()));
        assert!(!enc[..n].contains(&0));
        let mut buf = enc[..n].to_vec();
        let m = decode_in_place(&mut buf).unwrap();
        assert_eq!(&buf[..m], src);
    }

    #[test]
    fn known_vectors() {
        // Vectors from the COBS paper / Wikipedia.
        fn enc(src: &[u8]) -> Vec<u8> {
            let mut out = [0u8; 16];
            let n = encode(src, &mut out);
            out[..n].to_vec()
        }
        assert_eq!(enc(&[0x00]), [0x01, 0x01]);
        assert_eq!(enc(&[0x00, 0x00]), [0x01, 0x01, 0x01]);
        assert_eq!(
            enc(&[0x11, 0x22, 0x00, 0x33]),
            [0x03, 0x11, 0x22, 0x02, 0x33]
        );
        assert_eq!(
            enc(&[0x11, 0x00, 0x00, 0x00]),
            [0x02, 0x11, 0x01, 0x01, 0x01]
        );
    }

    #[test]
    fn long_runs_and_edges() {
        round_trip(&[]);
        round_trip(&[0; 300]);
        let run: Vec<u8> = (0..600).map(|i| (i % 255 + 1) as u8).collect();
        round_trip(&run[..253]);
        round_trip(&run[..254]);
        round_trip(&run[..255]);
        round_trip(&run);
        assert_eq!(decode_in_place(&mut [0x05, 1, 2]), None);
    }
}
