// A key given twice is rejected at its second occurrence.

ris_macros::ris_model! {
    struct Twice;
    cabinets = 2;
    cabinets = 3;
}

fn main() {}
