//! The `ris_model!` macro's errors, as a user sees them: each bad invocation fails to
//! compile with a message that points at the offending token (the `0`, the unknown key,
//! the repeated key, the non-integer value, or the type's name when `cabinets` is
//! missing). And one good invocation, a user crate generating N = 3, compiles and runs.

#[test]
fn macro_errors_point_at_the_users_tokens() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*_fail.rs");
    t.pass("tests/ui/*_pass.rs");
}
