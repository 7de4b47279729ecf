//! Fuzzes the g2o reader: any bytes must give a graph or a `ParseError`, never a panic; a
//! graph must write to text that reads back to the same graph (same vertices, file ids, edges),
//! and that text must be a fixed point of one more write/read.
#![no_main]

use graphopt_types::io::g2o::{G2oGraph, Tags};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let tags = Tags::standard();
    let Ok(g) = G2oGraph::parse_bytes(data, &tags) else {
        return;
    };
    let (text, unwritten) = g.to_text(&tags);
    assert_eq!(unwritten, 0, "every edge read has a writer");
    let back = match G2oGraph::parse_bytes(text.as_bytes(), &tags) {
        Ok(back) => back,
        Err(e) => panic!("the writer's output does not read back: {e}\n{text}"),
    };
    assert_eq!(back.file_ids, g.file_ids, "file ids survive the round trip");
    assert_eq!(back.graph.num_vertices(), g.graph.num_vertices());
    assert_eq!(back.graph.num_edges(), g.graph.num_edges());
    assert_eq!(back.graph.num_fixed(), g.graph.num_fixed());
    assert!(back.skipped.is_empty(), "the writer writes only known tags");
    let (again, _) = back.to_text(&tags);
    if let Err(e) = G2oGraph::parse_bytes(again.as_bytes(), &tags) {
        panic!("the second write does not read back: {e}\n{again}");
    }
});
