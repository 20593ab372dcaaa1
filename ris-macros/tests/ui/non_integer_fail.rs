// `cabinets` takes an integer literal; a word is rejected at the word.

ris_macros::ris_model! {
    struct Spelled;
    cabinets = two;
}

fn main() {}
