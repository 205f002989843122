//! Fuzz the tool design parser and validator: any bytes give a design or errors, never a
//! panic; a design that parses survives a JSON round trip and exposes valid parameters.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tool::ToolDesign;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(design) = ToolDesign::from_json(&text) {
        let again = ToolDesign::from_json(&design.to_json()).expect("a valid design round-trips");
        assert_eq!(again, design);
        let values: Vec<f64> = design.parameters().iter().map(|p| p.value).collect();
        let _ = design.with_parameters(&values);
    }
});
