fn main() {
    println!("prtbake");
}
