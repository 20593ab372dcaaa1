// An unknown key is rejected at the key, naming it and the keys the macro accepts.

ris_macros::ris_model! {
    struct Painted;
    cabinets = 2;
    colour = 3;
}

fn main() {}
