// Links one module of lib/ with the modules it declares and nothing else (lib/CMakeLists.txt):
// an undefined reference here is a call into a module it does not declare.
int main() { return 0; }
