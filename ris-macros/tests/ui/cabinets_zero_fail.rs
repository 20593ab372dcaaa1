// `cabinets = 0` is rejected at the `0`: an array needs at least one cabinet.

ris_macros::ris_model! {
    struct Empty;
    cabinets = 0;
}

fn main() {}
