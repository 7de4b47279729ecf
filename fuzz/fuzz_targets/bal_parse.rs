//! Fuzzes the BAL reader: any bytes must give a problem or a `ParseError`, never a panic (nor
//! a giant allocation from the header's counts); a problem must write to text that reads back
//! to the same problem, bit for bit.
#![no_main]

use graphopt_types::BalProblem;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(p) = BalProblem::parse_bytes(data) else {
        return;
    };
    let text = p
        .to_text()
        .expect("a parsed problem's edges join its own cameras and points");
    let back = match BalProblem::parse_bytes(text.as_bytes()) {
        Ok(back) => back,
        Err(e) => panic!("the writer's output does not read back: {e}\n{text}"),
    };
    assert_eq!(back.cameras.len(), p.cameras.len());
    assert_eq!(back.points.len(), p.points.len());
    assert_eq!(back.observations(), p.observations());
    let again = back.to_text().expect("read back from BAL text");
    assert_eq!(again, text, "BAL text is a fixed point of read/write");
});
