# footprint.awk — who takes the flash and static RAM of build/arm/stub.elf: sums the input
# sections the linker kept (its -Map file, after --gc-sections) by the object they came from.
# Usage: awk -f arm/footprint.awk build/arm/stub.map
#   flash = .text* .rodata* .data* (initial values) + other loaded code; RAM = .data* .bss* COMMON

function group(file) {
    if (file ~ /gl_(excite|sos|speed)\.o$/) return "kit numerics (gl_excite, gl_sos, gl_speed)";
    if (file ~ /gl_[a-z]+\.o$/) return "kit protocol, shared (gl_device, gl_math, ...)";
    if (file ~ /stub_main\.o$/) return "stub_main: the gl_device instance + stub";
    return "libc, libm, libgcc, startup";
}

function add(sec, size, file,    g) {
    if (file == "" || size == 0) return;
    g = group(file);
    groups[g] = 1;
    if (sec ~ /^\.bss/ || sec ~ /^COMMON/) {
        ram[g] += size;
    } else if (sec ~ /^\.data/) {
        ram[g] += size;
        flash[g] += size;
    } else if (sec ~ /^\.(text|rodata|init|fini|ARM)/) {
        flash[g] += size;
    }
}

/Linker script and memory map/ { on = 1; next }
!on { next }
# " .sec 0xADDR 0xSIZE file" on one line, or the name alone and the rest on the next line.
/^ [.A-Z][^ ]*[ ]+0x[0-9a-f]+[ ]+0x[0-9a-f]+[ ]+[^ ]/ {
    add($1, strtonum_hex($3), $4); pending = ""; next
}
/^ [.A-Z][^ ]*$/ { pending = $1; next }
/^[ ]+0x[0-9a-f]+[ ]+0x[0-9a-f]+[ ]+[^ ]/ {
    if (pending != "") add(pending, strtonum_hex($2), $3);
    pending = ""; next
}
{ pending = "" }

function strtonum_hex(s,    i, c, v) {
    v = 0;
    s = tolower(substr(s, 3));
    for (i = 1; i <= length(s); i++) {
        c = index("0123456789abcdef", substr(s, i, 1)) - 1;
        v = v * 16 + c;
    }
    return v;
}

END {
    printf "  %-50s %8s %8s\n", "", "flash", "RAM";
    n = split("kit protocol, shared (gl_device, gl_math, ...)|kit numerics (gl_excite, gl_sos, gl_speed)|stub_main: the gl_device instance + stub|libc, libm, libgcc, startup", order, "|");
    for (i = 1; i <= n; i++) {
        g = order[i];
        printf "  %-50s %8d %8d\n", g, flash[g], ram[g];
        tf += flash[g]; tr += ram[g];
    }
    printf "  %-50s %8d %8d\n", "sum (before string merging)", tf, tr;
}
