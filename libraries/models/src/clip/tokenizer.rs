//! CLIP's byte-level BPE tokenizer: text clean-up, lower-casing, the pre-tokenising pattern,
//! byte-to-unicode mapping, BPE merges, start/end tokens, fixed context with truncation.
//!
//! Written here rather than with `tokenizers`: that crate's CLIP normaliser lacks open_clip's
//! ftfy and HTML clean-up, so it is exact only behind this module's `clean`, and slower;
//! `tools/handwritten-bench` measures both.

use crate::error::ModelError;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// The standard vocabulary (MIT, OpenAI CLIP; see `vocab/LICENSE`).
const SHIPPED_VOCAB: &[u8] = include_bytes!("../../vocab/bpe_simple_vocab_16e6.txt.gz");
/// Merges the standard CLIP vocabulary uses (49152 - 256 - 2), after its header line.
const MERGE_COUNT: usize = 48_894;
const START: &str = "<|startoftext|>";
const END: &str = "<|endoftext|>";

pub struct ClipTokenizer {
    encoder: HashMap<String, i64>,
    ranks: HashMap<(String, String), usize>,
    byte_chars: [char; 256],
    pattern: regex::Regex,
    start_id: i64,
    end_id: i64,
}

impl std::fmt::Debug for ClipTokenizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClipTokenizer")
            .field("vocab", &self.encoder.len())
            .finish()
    }
}

/// CLIP's reversible map from bytes to printable characters, and the bytes in CLIP's
/// vocabulary order (printable ones first, then the rest).
fn bytes_to_unicode() -> ([char; 256], Vec<u8>) {
    let mut order: Vec<u8> = (b'!'..=b'~').collect();
    order.extend(0xa1..=0xac);
    order.extend(0xae..=0xff);
    let mut table = ['\0'; 256];
    for &byte in &order {
        table[byte as usize] = char::from(byte);
    }
    let mut extra = 0;
    for byte in 0..=255u8 {
        if !order.contains(&byte) {
            table[byte as usize] = char::from_u32(256 + extra).unwrap_or('\u{fffd}');
            extra += 1;
            order.push(byte);
        }
    }
    (table, order)
}

impl ClipTokenizer {
    /// The tokenizer with the vocabulary shipped in core3d.
    pub fn shipped() -> Result<Self, ModelError> {
        Self::from_gzip(
            SHIPPED_VOCAB,
            Path::new("<shipped bpe_simple_vocab_16e6.txt.gz>"),
        )
    }

    /// A tokenizer from a `bpe_simple_vocab_16e6.txt.gz`-format file.
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|e| ModelError::io(path, e))?;
        Self::from_gzip(&bytes, path)
    }

    fn from_gzip(bytes: &[u8], origin: &Path) -> Result<Self, ModelError> {
        let mut text = String::new();
        flate2::read::GzDecoder::new(bytes)
            .read_to_string(&mut text)
            .map_err(|e| {
                ModelError::io(origin, format!("not a gzip-compressed BPE vocabulary: {e}"))
            })?;
        let merges: Vec<(String, String)> = text
            .split('\n')
            .skip(1)
            .take(MERGE_COUNT)
            .filter_map(|line| {
                let mut parts = line.split(' ');
                Some((parts.next()?.to_string(), parts.next()?.to_string()))
            })
            .collect();
        if merges.len() != MERGE_COUNT {
            return Err(ModelError::io(
                origin,
                format!(
                    "has {} merges, a CLIP vocabulary has {MERGE_COUNT}",
                    merges.len()
                ),
            ));
        }
        let (byte_chars, order) = bytes_to_unicode();
        let mut vocab: Vec<String> = order
            .iter()
            .map(|&b| byte_chars[b as usize].to_string())
            .collect();
        vocab.extend(
            order
                .iter()
                .map(|&b| format!("{}</w>", byte_chars[b as usize])),
        );
        vocab.extend(merges.iter().map(|(a, b)| format!("{a}{b}")));
        vocab.push(START.to_string());
        vocab.push(END.to_string());
        let encoder: HashMap<String, i64> = vocab
            .into_iter()
            .enumerate()
            .map(|(i, t)| (t, i as i64))
            .collect();
        let ranks = merges
            .into_iter()
            .enumerate()
            .map(|(i, pair)| (pair, i))
            .collect();
        let pattern = regex::Regex::new(
            r"(?i)<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|\p{L}+|\p{N}|[^\s\p{L}\p{N}]+",
        )
        .map_err(|e| ModelError::io(origin, e))?;
        Ok(Self {
            start_id: encoder[START],
            end_id: encoder[END],
            encoder,
            ranks,
            byte_chars,
            pattern,
        })
    }

    pub fn start_id(&self) -> i64 {
        self.start_id
    }

    pub fn end_id(&self) -> i64 {
        self.end_id
    }

    /// The BPE ids of `text`, without start/end tokens.
    pub fn encode(&self, text: &str) -> Vec<i64> {
        let cleaned = clean(text).to_lowercase();
        let mut ids = Vec::new();
        for piece in self.pattern.find_iter(&cleaned) {
            let piece = piece.as_str();
            if piece == START || piece == END {
                ids.push(self.encoder[piece]);
                continue;
            }
            let mapped: Vec<String> = piece
                .bytes()
                .map(|b| self.byte_chars[b as usize].to_string())
                .collect();
            for token in self.bpe(mapped) {
                // Every merge result is in the vocabulary by construction.
                if let Some(&id) = self.encoder.get(&token) {
                    ids.push(id);
                }
            }
        }
        ids
    }

    /// `[start, ids..., end]` padded with 0 to `context` tokens; longer texts are cut to
    /// `context` tokens whose last is the end token (CLIP's `truncate=True`).
    pub fn encode_padded(&self, text: &str, context: usize) -> Vec<i64> {
        let mut ids = Vec::with_capacity(context);
        ids.push(self.start_id);
        ids.extend(self.encode(text));
        ids.push(self.end_id);
        if ids.len() > context {
            ids.truncate(context);
            if let Some(last) = ids.last_mut() {
                *last = self.end_id;
            }
        }
        ids.resize(context, 0);
        ids
    }

    fn bpe(&self, mut word: Vec<String>) -> Vec<String> {
        if let Some(last) = word.last_mut() {
            last.push_str("</w>");
        }
        while word.len() > 1 {
            let best = word
                .windows(2)
                .enumerate()
                .filter_map(|(i, pair)| {
                    self.ranks
                        .get(&(pair[0].clone(), pair[1].clone()))
                        .map(|&rank| (rank, i))
                })
                .min();
            let Some((_, first_at)) = best else { break };
            let (first, second) = (word[first_at].clone(), word[first_at + 1].clone());
            let mut merged = Vec::with_capacity(word.len());
            let mut i = 0;
            while i < word.len() {
                if i + 1 < word.len() && word[i] == first && word[i + 1] == second {
                    merged.push(format!("{first}{second}"));
                    i += 2;
                } else {
                    merged.push(std::mem::take(&mut word[i]));
                    i += 1;
                }
            }
            word = merged;
        }
        word
    }
}

/// CLIP's `basic_clean` + `whitespace_clean`: the ftfy fixes that change ordinary text
/// (NFC, curly quotes, Latin ligatures, full-width forms, control characters), HTML entities
/// unescaped twice, whitespace runs collapsed to one space, trimmed. ftfy's mojibake repair is
/// not reproduced.
pub fn clean(text: &str) -> String {
    use unicode_normalization::UnicodeNormalization;
    let fixed: String = text.nfc().flat_map(fix_char).collect();
    let unescaped = unescape_html(&unescape_html(&fixed));
    unescaped.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn fix_char(c: char) -> Vec<char> {
    match c {
        '\u{2018}' | '\u{2019}' | '\u{201a}' | '\u{201b}' => vec!['\''],
        '\u{201c}' | '\u{201d}' | '\u{201e}' | '\u{201f}' => vec!['"'],
        '\u{fb00}' => vec!['f', 'f'],
        '\u{fb01}' => vec!['f', 'i'],
        '\u{fb02}' => vec!['f', 'l'],
        '\u{fb03}' => vec!['f', 'f', 'i'],
        '\u{fb04}' => vec!['f', 'f', 'l'],
        '\u{fb05}' | '\u{fb06}' => vec!['s', 't'],
        '\u{3000}' => vec![' '],
        '\u{ff01}'..='\u{ff5e}' => vec![char::from_u32(c as u32 - 0xfee0).unwrap_or(c)],
        '\t' | '\n' | '\r' => vec![c],
        c if c.is_control() => vec![],
        c => vec![c],
    }
}

/// HTML character references: the named ones text commonly carries, and numeric ones.
fn unescape_html(text: &str) -> String {
    const NAMED: &[(&str, char)] = &[
        ("amp", '&'),
        ("lt", '<'),
        ("gt", '>'),
        ("quot", '"'),
        ("apos", '\''),
        ("nbsp", '\u{a0}'),
        ("copy", '©'),
        ("reg", '®'),
        ("deg", '°'),
        ("hellip", '…'),
        ("ndash", '–'),
        ("mdash", '—'),
    ];
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        rest = &rest[at..];
        let end = rest.find(';').filter(|&end| end <= 10);
        let decoded = end.and_then(|end| {
            let name = &rest[1..end];
            let value =
                if let Some(number) = name.strip_prefix("#x").or_else(|| name.strip_prefix("#X")) {
                    u32::from_str_radix(number, 16)
                        .ok()
                        .and_then(char::from_u32)
                } else if let Some(number) = name.strip_prefix('#') {
                    number.parse::<u32>().ok().and_then(char::from_u32)
                } else {
                    NAMED.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
                };
            value.map(|c| (c, end + 1))
        });
        match decoded {
            Some((c, used)) => {
                out.push(c);
                rest = &rest[used..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize)]
    struct Case {
        text: String,
        ids: Vec<i64>,
    }

    #[derive(serde::Deserialize)]
    struct Reference {
        cases: Vec<Case>,
    }

    #[test]
    fn ids_match_the_reference_implementation() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/clip_token_reference.json");
        let reference: Reference =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert!(reference.cases.len() >= 10);
        let tokenizer = ClipTokenizer::shipped().unwrap();
        for case in &reference.cases {
            let mut ids = tokenizer.encode_padded(&case.text, 77);
            while ids.last() == Some(&0) {
                ids.pop();
            }
            assert_eq!(ids, case.ids, "text {:?}", case.text);
        }
    }

    #[test]
    fn a_photo_of_a_cat() {
        let tokenizer = ClipTokenizer::shipped().unwrap();
        let ids = tokenizer.encode_padded("a photo of a cat", 77);
        assert_eq!(&ids[..7], &[49406, 320, 1125, 539, 320, 2368, 49407]);
        assert!(ids[7..].iter().all(|&id| id == 0));
        assert_eq!(ids.len(), 77);
    }

    #[test]
    fn long_text_is_cut_with_the_end_token_last() {
        let tokenizer = ClipTokenizer::shipped().unwrap();
        let ids = tokenizer.encode_padded(&"chair ".repeat(100), 77);
        assert_eq!(ids.len(), 77);
        assert_eq!(ids[0], 49406);
        assert_eq!(ids[76], 49407);
        assert!(ids[1..76]
            .iter()
            .all(|&id| id == tokenizer.encode("chair")[0]));
    }

    #[test]
    fn clean_up_by_hand() {
        assert_eq!(clean("  a\t\tb \n c  "), "a b c");
        assert_eq!(clean("&amp;amp; &lt;3 &#65;&#x42;"), "& <3 AB");
        assert_eq!(
            clean("\u{201c}hi\u{201d} \u{fb01}ne \u{ff21}"),
            "\"hi\" fine A"
        );
    }

    #[test]
    fn damaged_vocabulary_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vocab.txt.gz");
        std::fs::write(&path, b"not gzip").unwrap();
        let error = ClipTokenizer::from_file(&path).unwrap_err();
        assert!(error.to_string().contains("vocab.txt.gz"), "{error}");
    }
}
