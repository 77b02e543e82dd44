//! The picks reader on what lab AE systems and spreadsheets export: quoted fields, CRLF line
//! endings, a byte-order mark, `;` or tab delimiters, columns in any order; row numbers are line
//! numbers in the file whatever the line endings, comments and quoted line breaks.

use demae::sensors::picks::{parse_picks, parse_points_mm};
use demae::sensors::SensorArray;

/// (event, sensor, arrival, amplitude) of each pick read.
fn read(text: &str) -> Vec<(u64, String, f64, Option<f64>)> {
    parse_picks(text, &SensorArray::paper_six())
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
        .into_iter()
        .map(|h| (h.event_id, h.sensor_id, h.arrival_s, h.amplitude_db))
        .collect()
}

fn err(text: &str) -> String {
    parse_picks(text, &SensorArray::paper_six())
        .unwrap_err()
        .to_string()
}

/// The picks every form below holds.
fn expected() -> Vec<(u64, String, f64, Option<f64>)> {
    vec![
        (1, "S1".into(), 1.0e-5, Some(55.0)),
        (1, "S2".into(), 1.1e-5, None),
        (2, "S4".into(), 2.0e-5, Some(61.0)),
    ]
}

const PLAIN: &str =
    "event_id,sensor_id,arrival_s,amplitude_db\n1,S1,1.0e-5,55.0\n1,S2,1.1e-5,\n2,S4,2.0e-5,61\n";

#[test]
fn quoted_fields_are_unquoted_and_may_hold_the_delimiter() {
    let text = "\"event_id\",\"sensor_id\",\"arrival_s\",\"amplitude_db\",\"note\"\n\
                \"1\",\"S1\",\"1.0e-5\",\"55.0\",\"first, clean\"\n\
                1,\"S2\",1.1e-5,\"\",\"\"\"loud\"\" background\"\n\
                2,S4,2.0e-5,61,plain\n";
    assert_eq!(read(text), expected());
    // a quoted field with a line break in it: the next row's number is still its line
    let text = "event_id,sensor_id,arrival_s,note\n1,S1,1.0e-5,\"two\nlines\"\n1,S9,1.1e-5,x\n";
    let e = err(text);
    assert!(
        e.contains("row 4") && e.contains("sensor_id") && e.contains("`S9`"),
        "{e}"
    );
}

#[test]
fn crlf_line_endings_read_as_lf_and_keep_the_line_numbers() {
    assert_eq!(read(&PLAIN.replace('\n', "\r\n")), expected());
    let text = "# exported\r\n\r\nevent_id,sensor_id,arrival_s\r\n1,S1,1e-5\r\n1,S2,soon\r\n";
    let e = err(text);
    assert!(
        e.contains("row 5") && e.contains("arrival_s") && e.contains("`soon`"),
        "{e}"
    );
    // a comment line between rows (the `csv` crate's own record positions put the next row on
    // the comment's line, or with CRLF on the line before it)
    for eol in ["\n", "\r\n"] {
        let text =
            "event_id,sensor_id,arrival_s\n1,S1,1e-5\n# re-armed\n\n1,S2,late\n".replace('\n', eol);
        let e = err(&text);
        assert!(e.contains("row 5") && e.contains("`late`"), "{eol:?}: {e}");
    }
    // a value is not left with a `\r` on it (the last column of a CRLF file)
    let h = read("event_id,sensor_id,arrival_s,amplitude_db\r\n1,S1,1e-5,55.5\r\n");
    assert_eq!(h[0].3, Some(55.5));
}

#[test]
fn a_byte_order_mark_at_the_start_is_skipped() {
    assert_eq!(read(&format!("\u{feff}{PLAIN}")), expected());
    // before a comment line, with CRLF: the header is still found, the rows still numbered
    let text = "\u{feff}# lab export\r\nevent_id,sensor_id,arrival_s\r\n1,S1,x\r\n";
    let e = err(text);
    assert!(e.contains("row 3") && e.contains("`x`"), "{e}");
}

#[test]
fn semicolon_and_tab_delimited_files_are_read() {
    assert_eq!(read(&PLAIN.replace(',', ";")), expected());
    assert_eq!(read(&PLAIN.replace(',', "\t")), expected());
    // a decimal comma (a European locale) is not read: the value is named
    let e = err("event_id;sensor_id;arrival_s\n1;S1;1,0e-5\n");
    assert!(
        e.contains("row 2") && e.contains("arrival_s") && e.contains("`1,0e-5`"),
        "{e}"
    );
    // a comma anywhere in the header makes it a comma file
    let e = err("event_id,sensor_id,arrival_s;note\n1,S1,1e-5\n");
    assert!(
        e.contains("arrival_s") && e.contains("arrival_s;note"),
        "{e}"
    );
}

#[test]
fn columns_in_any_order_spaces_blank_and_indented_comment_lines() {
    let text = "  Amplitude_DB , arrival_s,extra, SENSOR_ID ,event_id\n\
                \n\
                55.0, 1.0e-5 ,a, S1 ,1\n\
                \x20\x20\x20\n\
                \x20\x20# an indented comment\n\
                ,1.1e-5,b,S2,1\n\
                61,2.0e-5,c,S4,2\n";
    assert_eq!(read(text), expected());
    // the row numbers count the blank and the comment lines
    let e = err(&text.replace(",1.1e-5,b,S2,1", ",1.1e-5,b,S2"));
    assert!(e.contains("row 6") && e.contains("found 4"), "{e}");
}

#[test]
fn hits_csv_rows_not_recorded_are_skipped_and_bad_flags_named() {
    let text = "event_id,sensor_id,arrival_s,amplitude_db,recorded,amplitude_unclipped_db\n\
                1,S1,1.0e-5,55.0,true,55.0\n\
                1,S3,1.05e-5,31.0,false,31.0\n\
                1,S2,1.1e-5,,TRUE,\n\
                2,S4,2.0e-5,61,1,61\n";
    assert_eq!(read(text), expected());
    let e = err(&text.replace("false", "maybe"));
    assert!(
        e.contains("row 3") && e.contains("`recorded`") && e.contains("`maybe`"),
        "{e}"
    );
}

#[test]
fn points_files_take_the_same_forms() {
    let p =
        parse_points_mm("\u{feff}\"x_mm\";\"y_mm\";\"z_mm\"\r\n3;-8;61\r\n-12;10;12\r\n").unwrap();
    assert_eq!(p.len(), 2);
    assert_eq!(p[1].0, None);
    assert!((p[1].1 - nalgebra::Vector3::new(-0.012, 0.01, 0.012)).norm() < 1e-15);
    let e = parse_points_mm("x_mm,y_mm\n1,2\n").unwrap_err().to_string();
    assert!(e.contains("z_mm") && e.contains("x_mm,y_mm"), "{e}");
}
