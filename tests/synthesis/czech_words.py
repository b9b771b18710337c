"""Common Czech words for the front end's property tests.

Hand-picked from the most frequent words of written and spoken Czech (function words,
pronouns, numerals, common nouns, verbs and adjectives), with every past-tense and coda-l
form the espeak-ng zero-length-phone issue named (byl, měl, řekl, král, Pavel, vůl, palma)
and more of the same shape, so the property test covers the cases that used to lose a phone.
"""

_TEXT = """
    a aby ale ani ano asi až bez bude budou by byl byla bylo byli být co či do dnes dobře
    domu další den děti dva dvě ho hned i já jak jako je jeho jej její jejich jen ještě
    jsem jsme jsou jste již k kam kde kdo když kolik která které který kvůli mají mám máme
    máte mezi mi mít mně mnoho moc mohl mohla moje můj musí my na nad nám nás naše ne nebo
    něco nějak někdo není nic nikdy no o od on ona oni ono opravdu po pod podle pokud potom
    pro proč protože před přes při pak rok roku s se si sice svůj své svou tady tak také
    takže tam ten tento teď to tohle toho tom tu tuto ty tyto u už v ve velmi víc však vy
    z za zde že člověk čas svět život práce město země voda ruka oko hlava noc ráno večer
    týden měsíc hodina chvíle slovo věc místo cesta dům škola kniha stůl okno dveře auto
    vlak pes kočka kůň pták ryba strom les pole hora řeka moře slunce měsíc hvězda nebe
    vítr déšť sníh zima jaro léto podzim matka otec bratr sestra syn dcera muž žena dítě
    přítel doktor učitel král královna princ pán paní pane Pavel Petr Karel Michal Jan
    Praha Brno Plzeň Ostrava Čechy Morava byl byla bylo byli měl měla mělo měli řekl řekla
    šel šla přišel přišla viděl slyšel chtěl mohl musel dostal udělal napsal začal stál
    seděl ležel spal jedl pil četl nesl vezl vedl rostl umřel zavřel otevřel vůl sůl
    stůl kůl palma palec věděl myslel bydlel pracoval volal hrál zpíval tančil plakal
    smál dělat mluvit říct vidět slyšet chtít moci muset jít jet přijít odejít dát vzít
    najít hledat čekat znát vědět myslet psát číst spát jíst pít hrát zpívat bydlet
    pracovat žít umřít koupit prodat platit stát sedět ležet běžet letět plavat dobrý
    špatný velký malý nový starý mladý dlouhý krátký vysoký nízký široký úzký teplý
    studený bílý černý červený zelený modrý žlutý krásný hezký šťastný smutný rychlý
    pomalý silný slabý těžký lehký plný prázdný první druhý třetí jeden jedna jedno tři
    čtyři pět šest sedm osm devět deset sto tisíc milion dobrý den ahoj děkuji prosím
    promiňte sbohem ano ne možná jistě určitě hlavně zvlášť skoro vždycky často někdy
    zítra včera dnes tady tam nahoře dole vlevo vpravo uvnitř venku blízko daleko
    čtvrtek pátek sobota neděle pondělí úterý středa leden únor březen duben květen
    červen červenec srpen září říjen listopad prosinec řeřicha čokoláda kolo mléko
    chléb maso sýr máslo vejce jablko hruška švestka brambora zelí polévka oběd večeře
    snídaně káva čaj pivo víno sklenice talíř lžíce vidlička nůž židle postel skříň
    koupelna kuchyně zahrada ulice náměstí nádraží letiště obchod banka pošta nemocnice
    kostel hrad zámek most silnice hřiště divadlo kino muzeum knihovna univerzita
    """

WORDS: tuple[str, ...] = tuple(_TEXT.split())
